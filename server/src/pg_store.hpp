// The PostgreSQL backend of Store (storage.hpp), over libpqxx: its own migrations (pg_schema.cpp), measurements
// partitioned by UTC day, exactly-once ingest across instances by a row lock on the device's committed seq.
#pragma once
#include <cstdint>
#include <exception>
#include <memory>
#include <string>

#include "storage.hpp"

namespace rams::server {

// Version of the PostgreSQL schema after migratePostgres() (pg_schema.cpp; SQLite's is kSchemaVersion).
inline constexpr int kPgSchemaVersion = 2;

void migratePostgres(const std::string& uri);
int64_t postgresSchemaVersion(const std::string& uri);
std::unique_ptr<Store> openPostgres(const std::string& uri, Store::Mode mode);
bool postgresTimedOut(const std::exception& error);
bool postgresConnectionLost(const std::exception& error);

}  // namespace rams::server
