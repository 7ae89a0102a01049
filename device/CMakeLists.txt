# device/: the sensor's software. core/ is the portable angle engine; sim/ simulates the IMU on a hinge
# (and, on the host, the whole device); the rest is the STM32F411 firmware and its drivers.
add_subdirectory(core)
add_subdirectory(sim)
