# gateway/: the rams-gateway program: its options (options.cpp) and its GET /status endpoint around the gateway
# loop of host/ (rams::host_relay), which rams-server --device runs too.
add_library(rams_gateway_lib STATIC src/options.cpp src/status_server.cpp)
add_library(rams::gateway ALIAS rams_gateway_lib)
target_include_directories(rams_gateway_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_gateway_lib PUBLIC rams::host_relay)
rams_project_target(rams_gateway_lib)

add_executable(rams-gateway src/main.cpp)
target_link_libraries(rams-gateway PRIVATE rams_gateway_lib)
rams_project_target(rams-gateway)
