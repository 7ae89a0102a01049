# bench/gateway: gateway ingest (decode + outbox commit) and outbox drain rates. `bench/gateway/run <build dir> <results dir>`.
add_executable(rams-bench-gateway gateway_bench.cpp)
target_link_libraries(rams-bench-gateway PRIVATE rams::host_relay)
rams_project_target(rams-bench-gateway)
# Smoke with loose bounds, ~3x below what was measured (CPU time, 4000 frames, loaded 2-core machine):
# Debug -O0 40000 frames/s and 34000 drained batches/s; ci (ASan+UBSan) 22900 and 6400. Release is faster.
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(gateway_bench_bounds 7000 2000)
else()
  set(gateway_bench_bounds 13000 11000)
endif()
add_test(NAME gateway_bench_smoke COMMAND rams-bench-gateway --frames 4000 --smoke ${gateway_bench_bounds})
set_tests_properties(gateway_bench_smoke PROPERTIES RUN_SERIAL TRUE LABELS "gateway;bench-smoke" TIMEOUT 60)
