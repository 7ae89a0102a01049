# Accuracy benchmark: bench/accuracy/run for the figures, ctest label bench-smoke for CI.
add_executable(rams-bench-accuracy main.cpp evaluation.cpp report.cpp)
target_link_libraries(rams-bench-accuracy PRIVATE rams_replay)
rams_project_target(rams-bench-accuracy)

# Short version: 3 seeds, -60..60° sweeps, bounds 3x the targets, so that an accuracy regression fails CI.
add_test(NAME bench.accuracy_smoke
  COMMAND rams-bench-accuracy --quick --seeds 3 --check-factor 3 --output ${CMAKE_CURRENT_BINARY_DIR}/smoke)
set_tests_properties(bench.accuracy_smoke PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT 240)
