# bench/: figures (accuracy, speed, memory). One folder per benchmark; bench/run runs them.
# Each speed smoke test is RUN_SERIAL: it measures speed, so a test running beside it must not take its CPU (the
# accuracy smoke measures no speed and runs beside the others).

# The Python benches (bench/load, bench/failover) drive the real programs with Debian's python3, which carries
# python3-websockets; their smokes go through rams_python_bench_smoke(<name> <timeout s> <script> <args>...).
find_program(RAMS_BENCH_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RAMS_BENCH_PYTHON)
  find_program(RAMS_BENCH_PYTHON python3 REQUIRED)
endif()
function(rams_python_bench_smoke name timeout script)
  add_test(NAME bench.${name}
    COMMAND ${RAMS_BENCH_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${script} --build-dir ${PROJECT_BINARY_DIR} ${ARGN})
  set_tests_properties(bench.${name} PROPERTIES RUN_SERIAL TRUE LABELS bench-smoke TIMEOUT ${timeout}
    ENVIRONMENT "RAMS_SERVER=$<TARGET_FILE:rams-server>;RAMS_GATEWAY=$<TARGET_FILE:rams-gateway>;RAMS_DEVICE_SIM=$<TARGET_FILE:rams-device-sim>;PYTHONDONTWRITEBYTECODE=1")
endfunction()

file(GLOB rams_bench_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT rams_bench_dirs)
foreach(dir IN LISTS rams_bench_dirs)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
