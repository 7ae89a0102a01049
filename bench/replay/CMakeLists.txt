# Replay speed (Google Benchmark): bench/replay/run for the figures, a loose smoke ctest for CI.
add_executable(rams-bench-replay replay_benchmark.cpp)
target_link_libraries(rams-bench-replay PRIVATE rams_replay benchmark::benchmark)
rams_project_target(rams-bench-replay)

# The ci preset runs with ASan/UBSan (several times slower than release): the bound is far below the
# 3 million/s release target and only catches gross regressions (the -O1 ASan build measured 249 k/s beside
# other tests).
add_test(NAME bench.replay_smoke COMMAND rams-bench-replay --smoke-min-rate=100000)
set_tests_properties(bench.replay_smoke PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT 120)
