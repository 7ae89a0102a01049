# bench/server: ingest rate and memory, live latency, history query. bench/server/run for the figures.
add_executable(rams-server-bench server_bench.cpp cpu_report.cpp)
target_link_libraries(rams-server-bench PRIVATE rams_server_lib)
target_include_directories(rams-server-bench PRIVATE ${PROJECT_SOURCE_DIR}/server/src)  # storage.hpp: openStore
rams_project_target(rams-server-bench)
# Smoke versions (~10 s together) with loose bounds; sanitizer builds are several times slower than release.
# Plain bounds are ~3x off what an -O1 build measured on the shared 2-core machine at load average 11-12
# (213 k measurements/s, live p99 124 ms, query p95 90 ms over 5 min); the ASan bounds are guesses, not measured.
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  set(server_bench_min_rate 15000)
  # 64 devices x 20 browsers saturate two cores under ASan: p99 1.15 s was seen with a build running beside it.
  set(server_bench_p99_ms 3000)
  # With the live tick, three 3 s runs at load 9-10 (session 3): p99 0.6, 1.4, 2.3 s with 99.8, 66 and 23 % of
  # the device batches delivered (the server is CPU-bound under ASan; full browser queues drop): no share checked.
  set(server_bench_min_delivered 0)
  set(server_bench_p95_ms 800)
else()
  set(server_bench_min_rate 70000)
  set(server_bench_p99_ms 400)
  set(server_bench_min_delivered 0.5)
  set(server_bench_p95_ms 300)
endif()
add_test(NAME server.bench_smoke_ingest COMMAND rams-server-bench ingest --seconds 4 --min-rate ${server_bench_min_rate})
# Browsers must get a fair share of the device batches (before the live tick a loaded machine delivered 40 %
# in release; with it, 100 %).
add_test(NAME server.bench_smoke_latency COMMAND rams-server-bench latency --seconds 3 --max-p99-ms ${server_bench_p99_ms}
  --min-delivered ${server_bench_min_delivered})
add_test(NAME server.bench_smoke_query COMMAND rams-server-bench query --query-minutes 5 --max-p95-ms ${server_bench_p95_ms})
set_tests_properties(server.bench_smoke_ingest server.bench_smoke_latency server.bench_smoke_query
  PROPERTIES RUN_SERIAL TRUE LABELS "server;bench-smoke" TIMEOUT 90)
