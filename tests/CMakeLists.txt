# tests/: one folder per component (tests/<component>/CMakeLists.txt). tests/fuzz is built by the fuzz preset only.
file(GLOB rams_test_dirs LIST_DIRECTORIES true RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/*)
list(SORT rams_test_dirs)
foreach(dir IN LISTS rams_test_dirs)
  if(NOT dir STREQUAL "fuzz" AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
