# device/: the sensor's software. core/ is the portable angle engine; sim/ simulates the IMU on a hinge
# (and, on the host, the whole device); drivers/, app/ and usb/ are the portable firmware (host-testable);
# board/ holds the board layers and board.hpp, registers/ the STM32F4 register headers, firmware/ the program
# (main, startup, linker scripts) of the STM32F411 and QEMU images (cross builds only).
if(CMAKE_CROSSCOMPILING)
  # Target-wide: fixed-size Eigen without allocation or asserts (asserts would pull in printf).
  add_compile_definitions(EIGEN_NO_MALLOC EIGEN_NO_DEBUG EIGEN_DONT_VECTORIZE)
endif()
add_subdirectory(core)
add_subdirectory(sim)
add_subdirectory(drivers)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/app/CMakeLists.txt)
  add_subdirectory(app)
endif()
add_subdirectory(usb)
add_subdirectory(registers)
add_subdirectory(sim/feed)  # after drivers/: it links the chip models
if(CMAKE_CROSSCOMPILING)
  add_subdirectory(firmware)
  add_subdirectory(${PROJECT_SOURCE_DIR}/tests/qemu ${PROJECT_BINARY_DIR}/tests/qemu)
endif()
