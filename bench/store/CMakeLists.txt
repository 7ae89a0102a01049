# bench/store: ingest through the PostgreSQL backend vs raw COPY, bytes per row on PostgreSQL and SQLite.
add_executable(rams-store-bench store_bench.cpp)
target_link_libraries(rams-store-bench PRIVATE rams_server_store rams::host)
target_include_directories(rams-store-bench PRIVATE ${PROJECT_SOURCE_DIR}/server/src)
target_compile_definitions(rams-store-bench PRIVATE RAMS_PG_CLUSTER_SCRIPT="${PROJECT_SOURCE_DIR}/tests/server/pg_cluster.sh")
rams_project_target(rams-store-bench)
