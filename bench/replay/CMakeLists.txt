# Replay speed (Google Benchmark): bench/replay/run for the figures, a loose smoke ctest for CI.
add_executable(rams-bench-replay replay_benchmark.cpp)
target_link_libraries(rams-bench-replay PRIVATE rams_replay benchmark::benchmark)
rams_project_target(rams-bench-replay)

# The ci preset runs with ASan/UBSan (several times slower than release): the bound is far below the
# 3 million/s release target and only catches gross regressions (the -O1 ASan build measured 249 k/s beside
# other tests).
# The smoke checks accuracy and speed bounds, so its own code (the header-only engine and simulator included) is
# built optimised and without sanitizers even in the ci preset, as a release build runs it: under ASan at -O1 the
# engine's moving update made it 4x slower, past any useful bound.
target_compile_options(rams-bench-replay PRIVATE -O2 -fno-sanitize=all)
add_test(NAME bench.replay_smoke COMMAND rams-bench-replay --smoke-min-rate=100000)
set_tests_properties(bench.replay_smoke PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT 120)
