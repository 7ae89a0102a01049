# proto/: the wire protocols. rams::proto is the binary device codec (host and firmware: no heap, no
# exceptions); the host types around it are in host/ (rams::host_codec); proto/json (rams::proto_json) is the framed JSON.
if(RAMS_FUZZ)
  # Coverage instrumentation for libFuzzer (tests/fuzz), here and in json/ (host/ does the same).
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
endif()

add_library(rams_proto STATIC
  src/cobs.cpp
  src/crc32c.cpp
  src/frame_codec.cpp
  src/payload_codec.cpp)
add_library(rams::proto ALIAS rams_proto)
target_include_directories(rams_proto PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(rams_proto PUBLIC cxx_std_20)
rams_project_target(rams_proto)
if(CMAKE_CROSSCOMPILING)
  # On the device the codec runs a few hundred times a second at most: size matters more than speed there
  # (the images' 96 KiB flash budget, device/firmware/CMakeLists.txt).
  target_compile_options(rams_proto PRIVATE -Os)
endif()

if(NOT CMAKE_CROSSCOMPILING)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/json/CMakeLists.txt)
    add_subdirectory(json)
  endif()
  # The tables for the web build; the fuzz preset builds only what its fuzzers link (its flags leave executables
  # that are not fuzzers without the sanitizer runtime).
  if(NOT RAMS_FUZZ)
    add_subdirectory(tools)
  endif()
endif()
