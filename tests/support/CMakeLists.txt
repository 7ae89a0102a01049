# tests/support: helpers shared by several component test suites (no Asio: cheap to compile).
add_library(rams_test_support STATIC child_process.cpp)
target_include_directories(rams_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
rams_test_support(rams_test_support)
