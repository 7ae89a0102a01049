# rams-device-sim: the firmware's application on the host with simulated sensors (see --help).
add_executable(rams-device-sim main.cpp host_link.cpp)
# The hello's firmware version, as in the firmware images (device/firmware/CMakeLists.txt).
target_compile_definitions(rams-device-sim PRIVATE RAMS_FIRMWARE_VERSION="${PROJECT_VERSION}")
# A host program: its options and logs on the layer every host program shares (host/).
target_link_libraries(rams-device-sim PRIVATE rams::app rams::sim_feed rams::host)
rams_project_target(rams-device-sim)
