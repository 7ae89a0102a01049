# rams::sim_feed: the simulator glue of the QEMU image, the host simulated device and the firmware tests
# (header-only): rams::sim feeding the register-level chip models (SensorFeed), and the ground-test motion.
add_library(rams_sim_feed INTERFACE)
add_library(rams::sim_feed ALIAS rams_sim_feed)
target_include_directories(rams_sim_feed INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_sim_feed INTERFACE rams::sim rams::drivers_models)
