# rams-server: gateway ingest, SQLite storage, REST, live fan-out (issue 6). Library for the tests and benches.
add_library(rams_server_lib
  src/sqlite.cpp
  src/schema.cpp
  src/store_write.cpp
  src/store_read.cpp
  src/writer.cpp
)
target_include_directories(rams_server_lib PUBLIC include)
target_link_libraries(rams_server_lib PUBLIC
  SQLite::SQLite3 OpenSSL::SSL OpenSSL::Crypto Boost::headers Threads::Threads nlohmann_json::nlohmann_json)
rams_project_target(rams_server_lib)
if(TARGET rams::proto_json)
  target_link_libraries(rams_server_lib PUBLIC rams::proto_json)
else()  # until proto/json has its CMake target: headers only
  target_include_directories(rams_server_lib PUBLIC ${PROJECT_SOURCE_DIR}/proto/json/include)
endif()
