# rams-device-sim: the firmware's application on the host with simulated sensors (see --help).
add_executable(rams-device-sim main.cpp host_link.cpp)
target_include_directories(rams-device-sim PRIVATE ${PROJECT_SOURCE_DIR}/device/board/include)
target_link_libraries(rams-device-sim PRIVATE rams::app rams::sim rams::drivers_models)
rams_project_target(rams-device-sim)
