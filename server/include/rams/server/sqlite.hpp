// Thin RAII wrapper over the SQLite C API: one Database per thread, prepared statements cached per SQL text.
#pragma once
#include <sqlite3.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <unordered_map>

namespace rams::server {

class SqliteError : public std::runtime_error {
 public:
  SqliteError(int code, const std::string& what) : std::runtime_error(what), code_(code) {}
  int code() const { return code_; }

 private:
  int code_;
};

class Statement {
 public:
  Statement(sqlite3* db, std::string_view sql);
  ~Statement();
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // Binding indexes start at 1, as in SQLite.
  Statement& bind(int index, int64_t value);
  Statement& bind(int index, double value);
  Statement& bind(int index, std::string_view value);
  Statement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
  Statement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
  Statement& bindNull(int index);
  Statement& bind(int index, const std::optional<std::string>& value);
  Statement& bind(int index, const std::optional<int64_t>& value);

  // Returns true while a row is available; throws SqliteError on failure.
  bool step();
  // Runs to completion (for statements without result rows) and resets.
  void run();
  void reset();

  int64_t columnInt(int column) const;
  double columnDouble(int column) const;
  std::string columnText(int column) const;
  bool columnIsNull(int column) const;
  std::optional<int64_t> columnOptionalInt(int column) const;
  std::optional<std::string> columnOptionalText(int column) const;

 private:
  sqlite3* db_;
  sqlite3_stmt* statement_ = nullptr;
};

class Database {
 public:
  static constexpr bool kPostgres = false;
  using Stmt = Statement;
  enum class Mode { read_write, read_only };
  Database(const std::string& path, Mode mode);
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  void exec(std::string_view sql);
  // A statement owned by this connection, prepared once per distinct SQL text and reset before it is returned.
  Statement& cached(const std::string& sql);
  int64_t changes() const;
  int64_t lastInsertId() const;
  sqlite3* handle() const { return db_; }
  // Statements still running at the deadline are interrupted (SqliteError with SQLITE_INTERRUPT); nullopt: none.
  void setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline);
  static bool interrupted(const SqliteError& error);

 private:
  sqlite3* db_ = nullptr;
  std::optional<std::chrono::steady_clock::time_point> deadline_;
  std::unordered_map<std::string, std::unique_ptr<Statement>> statements_;
};

// BEGIN IMMEDIATE ... COMMIT; rolls back if destroyed without commit().
class Transaction {
 public:
  explicit Transaction(Database& db);
  ~Transaction();
  void commit();

 private:
  Database& db_;
  bool done_ = false;
};

// SAVEPOINT inside a transaction: release() keeps what ran since, rollback() undoes it; either ends it.
class Savepoint {
 public:
  explicit Savepoint(Database& db);
  void release();
  void rollback();

 private:
  Database& db_;
};

// A passive WAL checkpoint: copies what it can into the database file without waiting for readers.
void checkpointPassive(Database& db);

// SQLite's online backup of the database at source_path into target_path: pages are copied in steps, restarted
// when the writer changes the source meanwhile, so it is safe while the server runs and yields a consistent
// snapshot.
void backupDatabase(const std::string& source_path, const std::string& target_path);

}  // namespace rams::server
