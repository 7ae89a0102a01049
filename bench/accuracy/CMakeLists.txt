# Accuracy benchmark: bench/accuracy/run for the figures, ctest label bench-smoke for CI.
add_executable(rams-bench-accuracy main.cpp evaluation.cpp report.cpp)
target_link_libraries(rams-bench-accuracy PRIVATE rams_replay)
rams_project_target(rams-bench-accuracy)

# Short version: 1 seed, -60..60° sweeps, bounds 3x the targets, so that an accuracy regression fails CI.
# The smoke runs the engine over minutes of simulated data, so its own code (the header-only engine and simulator included) is
# built optimised and without sanitizers even in the ci preset, as a release build runs it: under ASan at -O1 the
# engine's moving update made it 4x slower, past any useful bound.
target_compile_options(rams-bench-accuracy PRIVATE -O2 -fno-sanitize=all)
add_test(NAME bench.accuracy_smoke
  COMMAND rams-bench-accuracy --quick --seeds 1 --check-factor 3 --output ${CMAKE_CURRENT_BINARY_DIR}/smoke)
# It checks accuracy, not speed, so it need not run alone; its cost makes ctest start it first, beside the others,
# instead of last and alone (three minutes on one core of two).
set_tests_properties(bench.accuracy_smoke PROPERTIES LABELS bench-smoke TIMEOUT 480 COST 1000)
