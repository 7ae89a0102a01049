# Framed JSON protocol (gateway <-> server <-> browser). Host only: it needs nlohmann-json.
add_library(rams_proto_json
  src/batch_summary.cpp
  src/interest.cpp
  src/command_args.cpp
  src/names.cpp
  src/parse.cpp
  src/serialize.cpp)
add_library(rams::proto_json ALIAS rams_proto_json)
target_include_directories(rams_proto_json PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(rams_proto_json PUBLIC nlohmann_json::nlohmann_json rams::proto)
target_compile_features(rams_proto_json PUBLIC cxx_std_20)
rams_project_target(rams_proto_json)
