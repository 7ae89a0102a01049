# bench/: figures (accuracy, speed, memory). One folder per benchmark; bench/run runs them.
# Each speed smoke test is RUN_SERIAL: it measures speed, so a test running beside it must not take its CPU (the
# accuracy smoke measures no speed and runs beside the others).
file(GLOB rams_bench_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT rams_bench_dirs)
foreach(dir IN LISTS rams_bench_dirs)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
