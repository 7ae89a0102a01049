# tests/: one folder per component (tests/<component>/CMakeLists.txt). tests/fuzz is built by the fuzz preset only.
# The database and message-bus clusters the tests start once per run (ctest fixtures in tests/server, used by
# tests/e2e too) are named in the top-level CMakeLists.txt (RAMS_PG_TEST_CLUSTER, RAMS_NATS_TEST_CLUSTER).
file(GLOB rams_test_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT rams_test_dirs)
foreach(dir IN LISTS rams_test_dirs)
  if(NOT dir STREQUAL "fuzz" AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
