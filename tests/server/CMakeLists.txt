rams_gtest(NAME rams_server_tests
  SOURCES test_store.cpp test_ingest.cpp test_rest.cpp test_live_commands.cpp
  LIBS rams_server_lib
  LABELS server
  TIMEOUT 120)
target_compile_definitions(rams_server_tests PRIVATE RAMS_SERVER_OPENAPI="${PROJECT_SOURCE_DIR}/server/openapi.json")
