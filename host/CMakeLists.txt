# host/: the host side of the device protocol, shared by rams-gateway, rams-server --device and ramsctl (none of
# them depends on another). Four libraries, each on the ones before:
#   rams::host_codec  the binary codec in host types (std::variant, std::vector); no Boost, so the fuzz build has it
#   rams::host        frame translation, device clock mapping, logging, options, Result; no Asio, so the replay
#                     and the benchmarks that link it compile as any other code
#   rams::host_link   the device link (serial port, TCP or stdin) on Asio
#   rams::host_relay  the gateway loop: device links -> durable outbox -> WebSocket uplink, commands back down
if(RAMS_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
endif()

add_library(rams_host_codec STATIC src/codec.cpp)
add_library(rams::host_codec ALIAS rams_host_codec)
target_include_directories(rams_host_codec PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_host_codec PUBLIC rams_proto)
rams_project_target(rams_host_codec)
if(RAMS_FUZZ)
  return()
endif()

add_library(rams_host STATIC
  src/heap.cpp
  src/log.cpp
  src/options.cpp
  src/time_mapper.cpp
  src/translate.cpp)
add_library(rams::host ALIAS rams_host)
target_include_directories(rams_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_host PUBLIC
  rams::proto rams::host_codec rams::proto_json Boost::program_options nlohmann_json::nlohmann_json)
rams_project_target(rams_host)

add_library(rams_host_link STATIC src/device_link.cpp)
add_library(rams::host_link ALIAS rams_host_link)
target_link_libraries(rams_host_link PUBLIC rams_host rams_asio)
# No Asio configuration macros here (such as BOOST_ASIO_NO_DEPRECATED): rams-server links these libraries, and
# Asio compiled with two settings in one program is an ODR violation (ASan saw socket::close read outside its object).
rams_project_target(rams_host_link)

add_library(rams_host_relay STATIC
  src/batcher.cpp
  src/command_tracker.cpp
  src/gateway.cpp
  src/gateway_status.cpp
  src/outbox.cpp
  src/uplink.cpp
  src/uplink_plain.cpp
  src/uplink_tls.cpp)
add_library(rams::host_relay ALIAS rams_host_relay)
target_link_libraries(rams_host_relay PUBLIC rams_host_link SQLite::SQLite3)
rams_project_target(rams_host_relay)
