# Speed of the framed JSON codec on measurement batches (need: 1 kHz x 64 devices = 64,000 samples/s).
add_executable(proto_json_bench proto_json_bench.cpp)
target_link_libraries(proto_json_bench PRIVATE rams::proto_json benchmark::benchmark)
rams_project_target(proto_json_bench)
# Smoke run in ctest: fails if serializing or parsing per CPU second falls ~3x below the release figure
# (half the system's 64,000 samples/s under the sanitizers); the bench itself shows the real margin.
add_test(NAME proto_json_bench_smoke COMMAND proto_json_bench --smoke)
set_tests_properties(proto_json_bench_smoke PROPERTIES RUN_SERIAL TRUE LABELS "proto_json;bench_smoke" TIMEOUT 60)
