// The PostgreSQL backend's transactions and connections; its operations are SqlStore's (sql_store.hpp).
#include "pg_store.hpp"

#include <pqxx/pqxx>

#include "sql_store.hpp"

namespace rams::server {

namespace {
class PgStore final : public SqlStore<PgDatabase> {
 public:
  PgStore(const std::string& uri, Mode mode) : SqlStore(uri) {
    if (mode == Mode::reader) db_.setReadOnly();
  }
  void begin() override { db_.begin(); }
  void commit() override { db_.commit(); }
  void rollback() override { db_.rollback(); }
  void savepoint() override { db_.exec("SAVEPOINT job"); }
  void releaseSavepoint() override { db_.exec("RELEASE job"); }
  void rollbackSavepoint() override {
    db_.exec("ROLLBACK TO job");
    db_.exec("RELEASE job");
  }
  void setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline) override {
    db_.setDeadline(deadline);
  }
};
}  // namespace

std::unique_ptr<Store> openPostgres(const std::string& uri, Store::Mode mode) {
  return std::make_unique<PgStore>(uri, mode);
}

bool postgresConnectionLost(const std::exception& error) {
  return dynamic_cast<const pqxx::broken_connection*>(&error) != nullptr;
}

bool postgresTimedOut(const std::exception& error) {
  const auto* sql = dynamic_cast<const pqxx::sql_error*>(&error);
  return sql != nullptr && sql->sqlstate() == "57014";  // query_canceled: statement_timeout passed
}

}  // namespace rams::server
