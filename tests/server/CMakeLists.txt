# The Beast test clients and the server fixture, compiled once (each test file sees only declarations); the
# clients' TLS instantiations in a unit of their own (clients.hpp).
add_library(rams_server_test_support STATIC server_fixture.cpp tls_clients.cpp temp_dir.cpp)
target_link_libraries(rams_server_test_support PUBLIC rams_server_lib GTest::gtest)
rams_test_support(rams_server_test_support)

rams_gtest(NAME rams_server_tests
  SOURCES test_hub_parts.cpp test_ingest.cpp test_rest.cpp test_live_commands.cpp test_tls.cpp test_admission.cpp test_memory.cpp test_readers.cpp test_names.cpp test_identity.cpp test_defaults.cpp test_calibration.cpp
    test_limits_rest.cpp test_nats_bus.cpp
  LIBS rams_server_test_support rams_test_support
  LABELS server
  TIMEOUT 120)
rams_precompile_headers(rams_server_tests "${CMAKE_CURRENT_SOURCE_DIR}/server_fixture.hpp")

# The store suites on both backends (store_backends.hpp). ctest starts one PostgreSQL cluster for all their cases
# (a fixture: started before the first, stopped and removed after the last, failed or not); run alone, the binary
# starts its own. It listens on a unix socket in the build tree only.
add_test(NAME server.pg_cluster_start COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pg_cluster.sh start ${RAMS_PG_TEST_CLUSTER})
add_test(NAME server.pg_cluster_stop COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/pg_cluster.sh stop ${RAMS_PG_TEST_CLUSTER})
set_tests_properties(server.pg_cluster_start PROPERTIES FIXTURES_SETUP pg_cluster LABELS server TIMEOUT 90)
set_tests_properties(server.pg_cluster_stop PROPERTIES FIXTURES_CLEANUP pg_cluster LABELS server TIMEOUT 60)
rams_gtest(NAME rams_store_tests
  SOURCES test_store.cpp test_limits.cpp test_pg_connection.cpp store_backends.cpp temp_dir.cpp
          ${PROJECT_SOURCE_DIR}/server/src/sanitizer_suppressions.cpp
  LIBS rams_server_store
  LABELS server
  TIMEOUT 120
  PROPERTIES FIXTURES_REQUIRED pg_cluster
    ENVIRONMENT "RAMS_TEST_PG_URI=postgresql:///postgres?host=${RAMS_PG_TEST_CLUSTER}&user=rams")
target_include_directories(rams_store_tests PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_compile_definitions(rams_store_tests PRIVATE RAMS_PG_CLUSTER_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/pg_cluster.sh")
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
  # The same on the PostgreSQL backend, in the tests' cluster (a new database): ingest exactly once, commands,
  # calibration through the server's store on PostgreSQL.
  add_test(NAME server.local_device_postgres COMMAND ${RAMS_SERVER_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_local_device.py)
  set_tests_properties(server.local_device_postgres PROPERTIES LABELS server TIMEOUT 150 FIXTURES_REQUIRED pg_cluster ENVIRONMENT
    "RAMS_SERVER=$<TARGET_FILE:rams-server>;RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>;RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>;PYTHONDONTWRITEBYTECODE=1;E2E_TIMEOUT=140;RAMS_E2E_PG_URI=postgresql:///postgres?host=${RAMS_PG_TEST_CLUSTER}&user=rams")
  # token add|list|revoke, backup and migrate on the shared options layer.
  add_test(NAME server.maintenance_commands
           COMMAND ${RAMS_SERVER_TEST_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_maintenance_commands.py)
  set_tests_properties(server.maintenance_commands PROPERTIES LABELS server TIMEOUT 60 ENVIRONMENT
    "RAMS_SERVER=$<TARGET_FILE:rams-server>;PYTHONDONTWRITEBYTECODE=1")
endif()
