# rams-server: gateway ingest, storage (SQLite, or PostgreSQL through libpqxx), REST, live fan-out. The library carries everything
# but main(), for the tests and benchmarks.
# The store (storage.hpp) with both backends, and the typed rows' JSON: apart, so the store tests build without
# the network code.
add_library(rams_server_store
  src/sqlite.cpp
  src/schema.cpp
  src/store_write.cpp
  src/store_read.cpp
  src/store_limits.cpp
  src/sql_store.cpp
  src/pg_database.cpp
  src/pg_schema.cpp
  src/pg_store.cpp
  src/storage.cpp
  src/token_cache.cpp
  src/writer.cpp
  src/rest_json.cpp
  src/export_meta.cpp
)
target_include_directories(rams_server_store PUBLIC include PRIVATE src)
target_link_libraries(rams_server_store PUBLIC
  rams::proto_json rams::core rams::host SQLite::SQLite3 PkgConfig::PQXX OpenSSL::Crypto nlohmann_json::nlohmann_json)
rams_project_target(rams_server_store)

add_library(rams_server_lib
  src/compression.cpp
  src/config.cpp
  src/live_fanout.cpp
  src/device_registry.cpp
  src/ingest_ledger.cpp
  src/command_tracker.cpp
  src/hub.cpp
  src/ingest.cpp
  src/gateway_records.cpp
  src/rest.cpp
  src/url.cpp
  src/auth.cpp
  src/csv_export.cpp
  src/metrics_text.cpp
  src/handlers_health.cpp
  src/handlers_devices.cpp
  src/handlers_measurements.cpp
  src/handlers_commands.cpp
  src/handlers_tests.cpp
  src/handlers_limits.cpp
  src/handlers_exports.cpp
  src/router.cpp
  src/static_files.cpp
  src/tls.cpp
  src/admission.cpp
  src/connection.cpp
  # Each session is one template on the stream; plain and TLS instantiations are separate translation units
  # (Beast costs minutes per unit under ASan: two small units build in parallel and rebuild alone).
  src/http_session_plain.cpp
  src/http_session_tls.cpp
  src/gateway_session_plain.cpp
  src/gateway_session_tls.cpp
  src/live_session_plain.cpp
  src/live_session_tls.cpp
  src/server.cpp
  # --nats: live data and presence between instances (libnats, a required Debian package: libnats-dev).
  src/nats_bus.cpp
  src/cluster_link.cpp
  src/peer_interest.cpp
)
target_include_directories(rams_server_lib PUBLIC include PRIVATE src)
# The default --web-root falls back to web/dist of this checkout (see defaultWebRoot()).
set_source_files_properties(src/config.cpp PROPERTIES COMPILE_DEFINITIONS RAMS_SERVER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(rams_server_lib PUBLIC
  rams_server_store rams::proto_json rams::host rams::core ZLIB::ZLIB PkgConfig::BROTLIENC rams_asio nlohmann_json::nlohmann_json PkgConfig::NATS)
rams_project_target(rams_server_lib)
rams_precompile_headers(rams_server_lib <boost/asio.hpp> <boost/beast/http.hpp> <nlohmann/json.hpp>)
# Its own definition differs from the precompiled header's.
set_source_files_properties(src/config.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

# --device: the gateway loop of host/ (device link, decoding, outbox) in the server process (local_devices.hpp).
# Apart from rams_server_lib so the tests and benchmarks do not pull it in.
add_library(rams_server_local_devices STATIC src/local_devices.cpp)
target_link_libraries(rams_server_local_devices PUBLIC rams_server_lib rams::host_relay)
rams_project_target(rams_server_local_devices)

add_executable(rams-server src/main.cpp src/sanitizer_suppressions.cpp)
target_link_libraries(rams-server PRIVATE rams_server_local_devices)
rams_project_target(rams-server)
