cmake_minimum_required(VERSION 3.25)
project(rams VERSION 0.1.0 LANGUAGES C CXX)

# Three kinds of build share this tree (see CMakePresets.json):
#   host      everything that runs on a PC: core on the host, simulator, services, tests, benchmarks
#   firmware  the STM32F411 / QEMU images (cross, selected by the toolchain file)
#   fuzz      clang + libFuzzer targets only (RAMS_FUZZ=ON)
option(RAMS_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(RamsTargets)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
enable_testing()

if(CMAKE_CROSSCOMPILING)
  add_subdirectory(proto)
  add_subdirectory(device)
  return()
endif()

find_package(GTest REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)

if(RAMS_FUZZ)
  add_subdirectory(proto)
  add_subdirectory(host)  # only rams::host_codec here
  add_subdirectory(tests/fuzz)
  return()
endif()

find_package(Threads REQUIRED)
find_package(Boost 1.81 REQUIRED CONFIG COMPONENTS program_options)
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)
# Brotli has no CMake package on Debian 12, only pkg-config files (libbrotli-dev).
find_package(PkgConfig REQUIRED)
pkg_check_modules(BROTLIENC REQUIRED IMPORTED_TARGET libbrotlienc)
pkg_check_modules(BROTLIDEC REQUIRED IMPORTED_TARGET libbrotlidec)
# The PostgreSQL backend of the server's store (libpqxx 6.4 over libpq, Debian 12).
pkg_check_modules(PQXX REQUIRED IMPORTED_TARGET libpqxx>=6.4 libpq)
# The NATS C client (libnats-dev): rams-server --nats, live data and presence between instances.
pkg_check_modules(NATS REQUIRED IMPORTED_TARGET libnats)
find_package(OpenSSL REQUIRED)
find_package(benchmark REQUIRED)

# Asio and Beast (with OpenSSL for TLS): every target that instantiates them links rams_asio. Their templates
# dominate the build under the sanitizers, so the ci preset compiles that code at -O0 through
# RAMS_FAST_COMPILE_OPTIONS: one TLS session unit with ASan + UBSan takes 182 s at -O1 and 107 s at -O0 (54 s at -O1
# without sanitizers). UBSan's null, alignment, vptr, object-size, pointer-overflow and nonnull checks then still
# take half of that unit's 90 s of CPU (47 s without UBSan, 55 s without just these): the ci preset drops them for
# these targets only. ASan still stops on a null or out-of-bounds access there, and the checks that find logic
# errors (signed overflow, shifts, bounds, enums, bools, unreachable) stay on. Test code gets the same options
# (cmake/RamsTargets.cmake). The algorithm code, the stores and the protocol code keep -O1 and every UBSan check,
# and release builds are not affected.
set(RAMS_FAST_COMPILE_OPTIONS "" CACHE STRING
    "Extra compile options for code built for compile speed, not run speed: Asio/Beast users and test code")
add_library(rams_asio INTERFACE)
target_link_libraries(rams_asio INTERFACE Boost::headers OpenSSL::SSL OpenSSL::Crypto Threads::Threads)
target_compile_options(rams_asio INTERFACE ${RAMS_FAST_COMPILE_OPTIONS})
# GCC 12 false positive on Asio coroutine frames (operator new/delete of awaitable_frame_base).
target_compile_options(rams_asio INTERFACE $<$<CXX_COMPILER_ID:GNU>:-Wno-mismatched-new-delete>)

add_subdirectory(proto)
add_subdirectory(host)  # between proto/ and the programs: device link, translation, logging, options, relay
add_subdirectory(device)
add_subdirectory(gateway)
add_subdirectory(server)
add_subdirectory(ramsctl)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/web/CMakeLists.txt)
  add_subdirectory(web)  # the dashboard, built with npm into web/dist
endif()
# The database and message-bus clusters ctest starts once per run (fixtures in tests/server, used by tests/e2e and
# the bench smokes): set here, before tests/ and bench/ read them.
set(RAMS_PG_TEST_CLUSTER ${CMAKE_BINARY_DIR}/pg-test-cluster)
set(RAMS_NATS_TEST_CLUSTER ${CMAKE_BINARY_DIR}/nats-test-cluster)
add_subdirectory(tests)
add_subdirectory(bench)
