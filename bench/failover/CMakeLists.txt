# bench/failover smoke (label bench-smoke): 2 kill -9 rounds with a loose bound (the target is 5 s; 10 s leaves room
# for the ASan build of the ci preset on a loaded 2-core machine), exact counts at the end.
find_program(RAMS_FAILOVER_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RAMS_FAILOVER_PYTHON)
  find_program(RAMS_FAILOVER_PYTHON python3 REQUIRED)
endif()
add_test(NAME bench.failover_smoke
  COMMAND ${RAMS_FAILOVER_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/failover.py --build-dir ${PROJECT_BINARY_DIR}
          --devices 2 --rounds 2 --max-streaming-s 10)
set_tests_properties(bench.failover_smoke PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT 150
  ENVIRONMENT "RAMS_SERVER=$<TARGET_FILE:rams-server>;RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>;RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>;PYTHONDONTWRITEBYTECODE=1")
