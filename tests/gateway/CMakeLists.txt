# tests/gateway: unit tests of the gateway library, and system tests that run the real rams-gateway between a
# fake device on a pseudo-terminal and a scripted WebSocket server (loopback only, each test bounded in time).
rams_gtest(NAME gateway_unit_tests
  SOURCES outbox_test.cpp time_mapper_test.cpp config_test.cpp
  LIBS rams_gateway_lib
  LABELS gateway TIMEOUT 60)

rams_gtest(NAME gateway_system_tests
  SOURCES gateway_system_test.cpp tls_test.cpp fixtures.cpp
  LIBS rams_gateway_lib util
  LABELS gateway TIMEOUT 60)
target_compile_definitions(gateway_system_tests PRIVATE RAMS_GATEWAY_BINARY="$<TARGET_FILE:rams-gateway>")
add_dependencies(gateway_system_tests rams-gateway)

# Against the real device firmware on simulated sensors (rams-device-sim), with the real ramsctl and gateway.
if(TARGET rams-device-sim)
  rams_gtest(NAME gateway_device_sim_tests
    SOURCES device_sim_test.cpp fixtures.cpp
    LIBS rams_gateway_lib util
    LABELS gateway TIMEOUT 150)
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
