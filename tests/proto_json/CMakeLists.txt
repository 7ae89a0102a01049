# Framed JSON protocol: golden vectors, schemas, README examples, hostile input.
rams_gtest(NAME proto_json_tests
  SOURCES golden_vectors_test.cpp schema_test.cpp robustness_test.cpp batch_summary_test.cpp interest_test.cpp
  LIBS rams::proto_json
  LABELS proto_json
  TIMEOUT 60)
target_compile_definitions(proto_json_tests PRIVATE RAMS_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
