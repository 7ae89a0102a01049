// Which backend a location names, and what every backend shares.
#include "storage.hpp"

#include "pg_store.hpp"
#include "sql_store.hpp"

namespace rams::server {

bool isPostgresLocation(std::string_view location) {
  return location.starts_with("postgresql://") || location.starts_with("postgres://");
}

std::string locationForLog(std::string_view location) {
  if (!isPostgresLocation(location)) return std::string(location);
  // scheme://user:password@host...: the password is what lies between the first ':' after "//" and the '@'.
  const size_t start = location.find("//") + 2;
  const size_t at = location.find('@', start);
  const size_t colon = location.find(':', start);
  if (at == std::string_view::npos || colon == std::string_view::npos || colon > at) return std::string(location);
  std::string out(location.substr(0, colon + 1));
  out += "***";
  out += location.substr(at);
  return out;
}

void migrateStore(const std::string& location) {
  if (isPostgresLocation(location)) {
    migratePostgres(location);
    return;
  }
  Database db(location, Database::Mode::read_write);
  configureConnection(db, true);
  migrate(db);
}

std::unique_ptr<Store> openStore(const std::string& location, Store::Mode mode) {
  if (isPostgresLocation(location)) return openPostgres(location, mode);
  return std::make_unique<SqliteStore>(location, mode);
}

bool queryTimedOut(const std::exception& error) {
  if (const auto* sqlite = dynamic_cast<const SqliteError*>(&error)) return Database::interrupted(*sqlite);
  return postgresTimedOut(error);
}

bool databaseUnreachable(const std::exception& error) { return postgresConnectionLost(error); }

limits::EffectiveLimits Store::effectiveLimits(const std::string& serial, std::optional<int64_t> test_id) {
  if (test_id) {
    if (auto own = limits(serial, test_id)) return {std::move(own), "test"};
  }
  if (auto device = limits(serial, std::nullopt)) return {std::move(device), "device"};
  return {};
}

}  // namespace rams::server
