# rams::proto_host: host types (std::variant, std::vector) on top of rams::proto.
add_library(rams_proto_host STATIC src/host_codec.cpp)
add_library(rams::proto_host ALIAS rams_proto_host)
target_include_directories(rams_proto_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_proto_host PUBLIC rams_proto)
rams_project_target(rams_proto_host)
