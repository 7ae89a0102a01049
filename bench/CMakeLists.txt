# bench/: figures (accuracy, speed, memory). One folder per benchmark; bench/run runs them.
file(GLOB rams_bench_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT rams_bench_dirs)
foreach(dir IN LISTS rams_bench_dirs)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
    # The smoke runs measure speed: run each alone, so that a parallel test does not take its CPU.
    get_property(rams_bench_tests DIRECTORY ${dir} PROPERTY TESTS)
    if(rams_bench_tests)
      set_tests_properties(${rams_bench_tests} PROPERTIES RUN_SERIAL TRUE)
    endif()
  endif()
endforeach()
