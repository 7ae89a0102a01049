# Project-wide target settings. Every target the project builds from its own sources calls
# rams_project_target(); third-party headers come in as SYSTEM includes and are not held to -Werror.
function(rams_project_target target)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    return()
  endif()
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor)
  set_target_properties(${target} PROPERTIES COMPILE_WARNING_AS_ERROR ON)
endfunction()

# Test code (the test cases, fixtures and clients, not the code under test, which is in the libraries they link)
# gets RAMS_FAST_COMPILE_OPTIONS (top-level CMakeLists.txt): in the ci preset -O0 without UBSan's costliest checks,
# which cuts its sanitized compile CPU by half to two thirds (log_test.cpp 16.2 -> 5.7 s, test_store.cpp 15.5 ->
# 7.1 s). ASan and the logic-error UBSan checks stay on.

# A library of test fixtures or clients, compiled as test code.
function(rams_test_support target)
  rams_project_target(${target})
  target_compile_options(${target} PRIVATE ${RAMS_FAST_COMPILE_OPTIONS})
endfunction()

# A GoogleTest executable registered with ctest, one ctest entry per test case.
#   rams_gtest(NAME name SOURCES ... LIBS ... [ENGINE] [LABELS ...] [TIMEOUT s])
# ENGINE: the test's own sources run the header-only angle engine or simulator over long recordings, so they keep
# the project's optimisation (at -O0 they would compile faster but run several times slower).
function(rams_gtest)
  cmake_parse_arguments(T "ENGINE" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS;PROPERTIES" ${ARGN})
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 120)
  endif()
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  rams_project_target(${T_NAME})
  if(NOT T_ENGINE)
    target_compile_options(${T_NAME} PRIVATE ${RAMS_FAST_COMPILE_OPTIONS})
  endif()
  include(GoogleTest)
  gtest_discover_tests(${T_NAME}
    PROPERTIES TIMEOUT ${T_TIMEOUT} LABELS "${T_LABELS}" ${T_PROPERTIES}
    DISCOVERY_TIMEOUT 60)
endfunction()

# Precompiled headers for a target whose units all parse the same large headers (Beast, Asio, nlohmann-json): on an
# uncached build they cut such a unit's compile by up to half (a REST handler: 8.7 -> 4.8 s of CPU under the ci
# preset). Not with ccache, which cannot cache a unit built with one (and saves more).
#   rams_precompile_headers(target <header>...)
function(rams_precompile_headers target)
  if(CMAKE_CXX_COMPILER_LAUNCHER MATCHES "ccache")
    return()
  endif()
  target_precompile_headers(${target} PRIVATE ${ARGN})
endfunction()
