# The Beast test clients and the server fixture, compiled once (each test file sees only declarations); the
# clients' TLS instantiations in a unit of their own (clients.hpp).
add_library(rams_server_test_support STATIC server_fixture.cpp tls_clients.cpp)
target_link_libraries(rams_server_test_support PUBLIC rams_server_lib GTest::gtest)
rams_project_target(rams_server_test_support)

rams_gtest(NAME rams_server_tests
  SOURCES test_store.cpp test_hub_parts.cpp test_ingest.cpp test_rest.cpp test_live_commands.cpp test_tls.cpp test_admission.cpp test_memory.cpp test_readers.cpp test_names.cpp test_identity.cpp test_defaults.cpp test_calibration.cpp
    test_limits.cpp test_limits_rest.cpp test_nats_bus.cpp
  LIBS rams_server_test_support rams_test_support
  LABELS server
  TIMEOUT 120)
# test_limits.cpp reaches the limits and compression units directly (server/src).
target_include_directories(rams_server_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_link_libraries(rams_server_tests PRIVATE PkgConfig::BROTLIDEC)  # decodes the brotli responses
target_compile_definitions(rams_server_tests PRIVATE RAMS_SERVER_OPENAPI="${PROJECT_SOURCE_DIR}/server/openapi.json"
  RAMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# test_tls.cpp runs the real program (exit code on a bad certificate, reload on SIGHUP).
target_compile_definitions(rams_server_tests PRIVATE RAMS_SERVER_BINARY="$<TARGET_FILE:rams-server>")
# test_nats_bus.cpp starts a NATS cluster of its own.
target_compile_definitions(rams_server_tests PRIVATE RAMS_NATS_CLUSTER_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/nats_cluster.sh")
add_dependencies(rams_server_tests rams-server)

# A 3-node nats-server cluster with JetStream on loopback (nats_cluster.sh) for the multi-instance tests: ctest
# starts it once before the first test that requires the fixture and stops it after the last, failed or not; a
# test run alone starts its own. The client URLs are in ${RAMS_NATS_TEST_CLUSTER}/urls.
set(RAMS_NATS_TEST_CLUSTER ${CMAKE_BINARY_DIR}/nats-test-cluster CACHE INTERNAL "")
add_test(NAME server.nats_cluster_start COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nats_cluster.sh start ${RAMS_NATS_TEST_CLUSTER})
add_test(NAME server.nats_cluster_stop COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/nats_cluster.sh stop ${RAMS_NATS_TEST_CLUSTER})
set_tests_properties(server.nats_cluster_start PROPERTIES FIXTURES_SETUP nats_cluster LABELS server TIMEOUT 60)
set_tests_properties(server.nats_cluster_stop PROPERTIES FIXTURES_CLEANUP nats_cluster LABELS server TIMEOUT 30)

# rams-server --device against rams-device-sim on a pty (python3, the e2e harness; no compile time).
find_program(RAMS_SERVER_TEST_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(RAMS_SERVER_TEST_PYTHON)
  add_test(NAME server.local_device COMMAND ${RAMS_SERVER_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_local_device.py)
  set_tests_properties(server.local_device PROPERTIES LABELS server TIMEOUT 150 ENVIRONMENT
    "RAMS_SERVER=$<TARGET_FILE:rams-server>;RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>;RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>;PYTHONDONTWRITEBYTECODE=1;E2E_TIMEOUT=140")
  # token add|list|revoke, backup and migrate on the shared options layer.
  add_test(NAME server.maintenance_commands
           COMMAND ${RAMS_SERVER_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_maintenance_commands.py)
  set_tests_properties(server.maintenance_commands PROPERTIES LABELS server TIMEOUT 60 ENVIRONMENT
    "RAMS_SERVER=$<TARGET_FILE:rams-server>;PYTHONDONTWRITEBYTECODE=1")
endif()
