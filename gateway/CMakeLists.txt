# gateway/: rams_gateway_lib (device link, time mapping, outbox, uplink, status) and the rams-gateway program.
add_library(rams_gateway_lib STATIC
  src/config.cpp
  src/device_link.cpp
  src/gateway.cpp
  src/log.cpp
  src/outbox.cpp
  src/status_server.cpp
  src/time_mapper.cpp
  src/translate.cpp
  src/uplink.cpp
  src/uplink_plain.cpp
  src/uplink_tls.cpp)
add_library(rams::gateway ALIAS rams_gateway_lib)
target_include_directories(rams_gateway_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_gateway_lib PUBLIC
  rams::proto rams::proto_host rams::proto_json rams_asio SQLite::SQLite3
  nlohmann_json::nlohmann_json)
# No Asio configuration macros here (such as BOOST_ASIO_NO_DEPRECATED): rams-server links this library, and Asio
# compiled with two settings in one program is an ODR violation (ASan saw socket::close read outside its object).
rams_project_target(rams_gateway_lib)
# GCC 12 false positive on Asio coroutine frames (operator new/delete of awaitable_frame_base).
target_compile_options(rams_gateway_lib PUBLIC -Wno-mismatched-new-delete)

add_executable(rams-gateway src/main.cpp)
target_link_libraries(rams-gateway PRIVATE rams_gateway_lib)
rams_project_target(rams-gateway)
