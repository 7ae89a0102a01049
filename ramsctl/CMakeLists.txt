# ramsctl: the RAMS command-line tool (host only). rams_replay holds the CSV reader and the replay passes,
# shared with tests/replay and the benchmarks so they measure exactly what the tool does.
add_library(rams_replay STATIC imu_csv.cpp replay.cpp smoother.cpp atomic_output.cpp options.cpp)
target_include_directories(rams_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rams_replay PUBLIC rams::sim rams::host)
if(TARGET rams::core)
  target_link_libraries(rams_replay PUBLIC rams::core)
endif()
rams_project_target(rams_replay)

# The field commands open devices with host/'s DeviceLink (one way to open a port, as the gateway).
add_executable(ramsctl main.cpp replay_command.cpp simulate_command.cpp field_commands.cpp field_common.cpp calibrate_command.cpp
               device_session.cpp)
target_link_libraries(ramsctl PRIVATE rams_replay rams::host_link nlohmann_json::nlohmann_json)
rams_project_target(ramsctl)
