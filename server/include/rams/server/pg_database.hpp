// A PostgreSQL connection (libpqxx) with the same statement API as the SQLite wrapper (sqlite.hpp), so the
// store's functions (store.hpp, limits.hpp) run on either: SQLite's "?"/"?N" placeholders become "$N" and
// "INSERT OR IGNORE" becomes "... ON CONFLICT DO NOTHING"; statements whose SQL differs further are written in
// both dialects where they are used (kPostgres). Values travel as text, so doubles are sent shortest round-trip.
#pragma once
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <unordered_map>
#include <utility>
#include <vector>

#include "rams/proto/json/messages.hpp"

namespace pqxx {
class failure;
class result;
class stream_to;
}  // namespace pqxx

namespace rams::server {

class PgDatabase;

class PgStatement {
 public:
  friend class PgDatabase;
  PgStatement(PgDatabase& db, std::string sql);
  ~PgStatement();
  PgStatement(const PgStatement&) = delete;
  PgStatement& operator=(const PgStatement&) = delete;

  PgStatement& bind(int index, int64_t value);
  PgStatement& bind(int index, double value);
  PgStatement& bind(int index, std::string_view value);
  PgStatement& bind(int index, const std::string& value) { return bind(index, std::string_view(value)); }
  PgStatement& bind(int index, const char* value) { return bind(index, std::string_view(value)); }
  PgStatement& bindNull(int index);
  PgStatement& bind(int index, const std::optional<std::string>& value);
  PgStatement& bind(int index, const std::optional<int64_t>& value);

  // The first step() runs the statement; each step moves to the next row of its result.
  bool step();
  void run();
  void reset();

  int64_t columnInt(int column) const;
  double columnDouble(int column) const;
  std::string columnText(int column) const;
  bool columnIsNull(int column) const;
  std::optional<int64_t> columnOptionalInt(int column) const;
  std::optional<std::string> columnOptionalText(int column) const;

 private:
  PgDatabase& db_;
  std::string sql_, name_;  // name_: prepared on the connection under it
  int64_t epoch_ = -1;      // the connection it was prepared on (PgDatabase::connection_epoch_)
  std::vector<std::optional<std::string>> params_;
  std::unique_ptr<pqxx::result> result_;
  long row_ = -1;
};

class PgDatabase {
 public:
  static constexpr bool kPostgres = true;
  using Stmt = PgStatement;

  explicit PgDatabase(const std::string& uri);
  ~PgDatabase();
  PgDatabase(const PgDatabase&) = delete;
  PgDatabase& operator=(const PgDatabase&) = delete;

  void exec(std::string_view sql);
  PgStatement& cached(const std::string& sql);
  int64_t changes() const { return changes_; }
  int64_t lastInsertId();
  // Runs sql with text parameters (nullopt: NULL) as given; for the backend's own statements.
  pqxx::result query(const std::string& sql, const std::vector<std::optional<std::string>>& params = {});
  // A cached() statement with its bound parameters, prepared on this connection first if it is not yet (parsed and
  // planned once per connection).
  pqxx::result queryPrepared(PgStatement& statement);
  // Readers' connections: every transaction read-only (kept across reconnects).
  void setReadOnly();
  // COPY into table's columns of the rows that rows() writes to the stream (as tuples).
  void copy(const std::string& table, const std::vector<std::string>& columns,
            const std::function<void(pqxx::stream_to&)>& rows);
  // Each statement after this is cancelled by the server at the deadline (statement_timeout); nullopt: none.
  void setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline);

  // The writer's transaction (see SqlStore): a day partition made in it is known to exist once it commits.
  void begin();
  void commit();
  void rollback();
  bool inTransaction() const { return in_transaction_; }
  // False once a statement found the connection lost. Outside a transaction the next statement connects again
  // (at most once per kReconnectInterval; prepared statements are prepared again); inside one it fails, since the
  // transaction's statements so far are gone with the connection.
  bool connected() const { return !broken_; }
  static constexpr std::chrono::seconds kReconnectInterval{1};
  // Creates the partition of each UTC day in [first_day, last_day] not known to exist, inside the transaction.
  void ensureDays(int64_t first_day, int64_t last_day);
  void forgetDay(int64_t day) { days_.erase(day); }

 private:
  friend class PgStatement;
  // Reconnects when the connection was lost and no transaction is open; throws when that fails or is too soon.
  void ensureConnected();
  void applySettings();
  void lost(const std::string& reason);
  bool connectionGone(const pqxx::failure& error) const;  // error means the session is over, not the statement  // the connection is gone: logged once, reconnect at the next chance  // what a new connection needs: message level, read-only mode, statement timeout
  void prepareOnConnection(PgStatement& statement);
  template <class F>
  auto guarded(F&& run);
  std::string uri_;
  bool broken_ = false;
  std::chrono::steady_clock::time_point last_attempt_{};
  int64_t connection_epoch_ = 0;  // counts connections: a statement prepared in an older one is prepared again
  bool read_only_ = false;
  int64_t statement_timeout_ms_ = 0;
  bool timeout_pending_ = false;  // statement_timeout_ms_ not yet sent on this connection
  bool in_transaction_ = false;
  std::set<int64_t> days_, new_days_;  // partitions known to exist; made in the open transaction
  struct Session;  // the libpqxx connection and the statement runner on it
  std::unique_ptr<Session> session_;
  int64_t changes_ = 0;
  std::unordered_map<std::string, std::unique_ptr<PgStatement>> statements_;
  int64_t prepared_ = 0;  // statements prepared so far: the next one's name
};

inline constexpr int64_t kDayNs = 86'400'000'000'000;
// The UTC day (days since 1970-01-01, floor) of t_ns, and the name of its measurements partition.
int64_t dayOf(int64_t t_ns);
std::string dayPartition(int64_t day);

// A PostgreSQL array literal ("{1,2,3}") of the values, doubles shortest round-trip: one parameter for unnest().
std::string pgArray(const std::vector<int64_t>& values);
std::string pgArray(const std::vector<double>& values);
// A number as PostgreSQL's text input reads it (a COPY field, an array element): the shortest text that reads back
// as the same value, NaN spelled as float8 input wants it; no escaping needed.
std::string pgNumber(int64_t value);
std::string pgNumber(double value);

// Stores a batch's rows into their day partitions (made first when new): one COPY when its times increase and
// rows_in_range is false (the device has no stored row within the batch's times), else one multi-row INSERT ... ON
// CONFLICT DO NOTHING. Returns (t_ns, angle_rad) of the rows it stored, in batch order (the first of equal t_ns).
std::vector<std::pair<int64_t, double>> insertMeasurements(PgDatabase& db, int64_t device_id,
                                                           const proto::json::MeasurementColumns& columns,
                                                           bool rows_in_range);
// Drops every day partition whose day ended at or before cutoff_ns; returns the rows they held and the end of the
// last day dropped (INT64_MIN: none).
std::pair<int64_t, int64_t> dropDaysBefore(PgDatabase& db, int64_t cutoff_ns);

// SQLite's statement text in PostgreSQL's: "?" and "?N" outside quotes become "$N", and "INSERT OR IGNORE INTO"
// gets "ON CONFLICT DO NOTHING" at its end.
std::string toPostgresSql(std::string_view sqlite);

}  // namespace rams::server
