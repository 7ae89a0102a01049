# tests/gateway: unit tests of the gateway library, and system tests that run the real rams-gateway between a
# fake device on a pseudo-terminal and a scripted WebSocket server (loopback only, each test bounded in time).
rams_gtest(NAME gateway_unit_tests
  SOURCES outbox_test.cpp time_mapper_test.cpp config_test.cpp translate_test.cpp command_tracker_test.cpp
  LIBS rams_gateway_lib
  LABELS gateway TIMEOUT 60)

# The fake device and scripted server peer, compiled once (a Beast translation unit costs minutes under ASan).
add_library(gateway_test_fixtures STATIC fixtures.cpp)
target_link_libraries(gateway_test_fixtures PUBLIC rams_gateway_lib rams_test_support util GTest::gtest)
target_compile_definitions(gateway_test_fixtures PRIVATE RAMS_GATEWAY_BINARY="$<TARGET_FILE:rams-gateway>")
rams_test_support(gateway_test_fixtures)
add_dependencies(gateway_test_fixtures rams-gateway)

rams_gtest(NAME gateway_system_tests
  SOURCES gateway_system_test.cpp failover_test.cpp tls_test.cpp
  LIBS gateway_test_fixtures
  LABELS gateway TIMEOUT 60)

# Against the real device firmware on simulated sensors (rams-device-sim), with the real ramsctl and gateway.
if(TARGET rams-device-sim)
  rams_gtest(NAME gateway_device_sim_tests
    SOURCES device_sim_test.cpp
    LIBS gateway_test_fixtures
    LABELS gateway TIMEOUT 150)
  # GCC 12 at -O1 with ASan warns falsely inside libstdc++'s std::regex (std::function in _State).
  set_source_files_properties(device_sim_test.cpp PROPERTIES COMPILE_OPTIONS -Wno-maybe-uninitialized)
  target_compile_definitions(gateway_device_sim_tests PRIVATE
    RAMS_GATEWAY_BINARY="$<TARGET_FILE:rams-gateway>"
    RAMS_DEVICE_SIM_BINARY="$<TARGET_FILE:rams-device-sim>"
    RAMSCTL_BINARY="$<TARGET_FILE:ramsctl>")
  add_dependencies(gateway_device_sim_tests rams-gateway rams-device-sim ramsctl)
  if(TARGET rams-server)
    target_compile_definitions(gateway_device_sim_tests PRIVATE RAMS_SERVER_BINARY="$<TARGET_FILE:rams-server>")
    add_dependencies(gateway_device_sim_tests rams-server)
  endif()
endif()
