rams_gtest(NAME replay_tests SOURCES imu_csv_test.cpp replay_command_test.cpp smoother_test.cpp repair_test.cpp LIBS rams_replay ENGINE LABELS replay
           TIMEOUT 180)
target_compile_definitions(replay_tests PRIVATE RAMSCTL_PATH="$<TARGET_FILE:ramsctl>")
add_dependencies(replay_tests ramsctl)
