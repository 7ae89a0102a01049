# bench/load smoke (label bench-smoke): 8 devices behind 2 gateways for 10 s with loose bounds (about 3x the
# release figures, and room for the ASan build of the ci preset), exact counts at the end.
find_program(RAMS_LOAD_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RAMS_LOAD_PYTHON)
  find_program(RAMS_LOAD_PYTHON python3 REQUIRED)
endif()
add_test(NAME bench.load_smoke
  COMMAND ${RAMS_LOAD_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/load.py --build-dir ${PROJECT_BINARY_DIR}
          --devices 8 --gateways 2 --seconds 10 --min-rate 260 --max-p99-ms 1500 --max-server-rss-mib 600)
set_tests_properties(bench.load_smoke PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT 240
  ENVIRONMENT "RAMS_SERVER=$<TARGET_FILE:rams-server>;RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>;RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>;PYTHONDONTWRITEBYTECODE=1")
