# bench/gateway: gateway ingest (decode + outbox commit) and outbox drain rates. `bench/gateway/run <build dir> <results dir>`.
add_executable(rams-bench-gateway gateway_bench.cpp)
target_link_libraries(rams-bench-gateway PRIVATE rams_gateway_lib)
rams_project_target(rams-bench-gateway)
# Smoke with loose bounds, CPU time: Debug -O0 measured 40000 frames/s and 34000 drained batches/s on the loaded
# 2-core machine; the ASan (ci) figure is not measured yet, so the bounds sit ~10x below the Debug ones.
add_test(NAME gateway_bench_smoke COMMAND rams-bench-gateway --frames 4000 --smoke 3000 300)
set_tests_properties(gateway_bench_smoke PROPERTIES LABELS "gateway;bench-smoke" TIMEOUT 60)
