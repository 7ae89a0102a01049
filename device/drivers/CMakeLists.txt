# Register-level sensor drivers behind the SpiBus interface (host and target), and register-level
# models of the chips (host tests, simulated device, QEMU image).
add_library(rams_drivers STATIC src/sensor_status.cpp src/adxl355.cpp src/bmi088.cpp)
add_library(rams::drivers ALIAS rams_drivers)
target_include_directories(rams_drivers PUBLIC include)
target_compile_options(rams_drivers PRIVATE -O2)
rams_project_target(rams_drivers)

add_library(rams_drivers_models INTERFACE)
add_library(rams::drivers_models ALIAS rams_drivers_models)
target_include_directories(rams_drivers_models INTERFACE models/include)
target_link_libraries(rams_drivers_models INTERFACE rams_drivers)
