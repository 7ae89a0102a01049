#include "rams/server/pg_database.hpp"

#include "rams/server/log.hpp"
#include "storage.hpp"

#include <pqxx/pqxx>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <unordered_map>

namespace rams::server {

std::string toPostgresSql(std::string_view sqlite) {
  std::string out;
  out.reserve(sqlite.size() + 32);
  constexpr std::string_view kIgnore = "INSERT OR IGNORE INTO";
  const bool ignore = sqlite.starts_with(kIgnore);
  if (ignore) {
    out += "INSERT INTO";
    sqlite.remove_prefix(kIgnore.size());
  }
  int highest = 0;
  bool quoted = false;
  for (size_t i = 0; i < sqlite.size(); ++i) {
    const char c = sqlite[i];
    if (c == '\'') quoted = !quoted;
    if (quoted || c != '?') {
      out += c;
      continue;
    }
    size_t end = i + 1;
    while (end < sqlite.size() && sqlite[end] >= '0' && sqlite[end] <= '9') ++end;
    int index = highest + 1;
    if (end > i + 1) std::from_chars(sqlite.data() + i + 1, sqlite.data() + end, index);
    highest = std::max(highest, index);
    out += '$';
    out += std::to_string(index);
    i = end - 1;
  }
  if (ignore) out += " ON CONFLICT DO NOTHING";
  return out;
}

PgStatement::PgStatement(PgDatabase& db, std::string sql) : db_(db), sql_(std::move(sql)) {}
PgStatement::~PgStatement() = default;

namespace {
std::optional<std::string>& slot(std::vector<std::optional<std::string>>& params, int index) {
  if (index < 1) throw std::out_of_range("statement parameter index " + std::to_string(index) + " is below 1");
  if (params.size() < static_cast<size_t>(index)) params.resize(static_cast<size_t>(index));
  return params[static_cast<size_t>(index - 1)];
}
}  // namespace

PgStatement& PgStatement::bind(int index, int64_t value) {
  slot(params_, index) = std::to_string(value);
  return *this;
}
PgStatement& PgStatement::bind(int index, double value) {
  char text[32];
  const auto [end, error] = std::to_chars(text, text + sizeof text, value);
  slot(params_, index) = std::string(text, end);
  return *this;
}
PgStatement& PgStatement::bind(int index, std::string_view value) {
  slot(params_, index) = std::string(value);
  return *this;
}
PgStatement& PgStatement::bindNull(int index) {
  slot(params_, index).reset();
  return *this;
}
PgStatement& PgStatement::bind(int index, const std::optional<std::string>& value) {
  return value ? bind(index, std::string_view(*value)) : bindNull(index);
}
PgStatement& PgStatement::bind(int index, const std::optional<int64_t>& value) {
  return value ? bind(index, *value) : bindNull(index);
}

bool PgStatement::step() {
  if (!result_) {
    result_ = std::make_unique<pqxx::result>(db_.queryPrepared(*this));
    row_ = -1;
  }
  ++row_;
  return row_ < static_cast<long>(result_->size());
}

void PgStatement::run() {
  step();
  reset();
}

void PgStatement::reset() {
  result_.reset();
  row_ = -1;
}

std::string PgStatement::columnText(int column) const {
  const auto field = (*result_)[static_cast<pqxx::result::size_type>(row_)][column];
  return field.is_null() ? std::string() : std::string(field.c_str(), field.size());
}
bool PgStatement::columnIsNull(int column) const {
  return (*result_)[static_cast<pqxx::result::size_type>(row_)][column].is_null();
}
int64_t PgStatement::columnInt(int column) const {
  const auto field = (*result_)[static_cast<pqxx::result::size_type>(row_)][column];
  if (field.is_null()) return 0;
  const char* text = field.c_str();
  if (text[0] == 't') return 1;  // boolean
  if (text[0] == 'f') return 0;
  int64_t value = 0;
  std::from_chars(text, text + field.size(), value);
  return value;
}
double PgStatement::columnDouble(int column) const {
  const auto field = (*result_)[static_cast<pqxx::result::size_type>(row_)][column];
  return field.is_null() ? 0.0 : std::strtod(field.c_str(), nullptr);
}
std::optional<int64_t> PgStatement::columnOptionalInt(int column) const {
  return columnIsNull(column) ? std::nullopt : std::optional<int64_t>(columnInt(column));
}
std::optional<std::string> PgStatement::columnOptionalText(int column) const {
  return columnIsNull(column) ? std::nullopt : std::optional<std::string>(columnText(column));
}

struct PgDatabase::Session {
  explicit Session(const std::string& uri) : connection(uri), runner(connection) {}
  pqxx::connection connection;
  // Statements run as they are sent; BEGIN, COMMIT and SAVEPOINT are sent like any other (PgDatabase::begin).
  pqxx::nontransaction runner;
};

namespace {
// Every wait on the server is bounded: a connection attempt, and (over TCP) a peer that stopped answering, which
// keepalives find. A URI that sets any of these keeps its own.
std::string withTimeouts(std::string uri) {
  for (const std::string_view parameter :
       {"connect_timeout=5", "keepalives_idle=10", "keepalives_interval=5", "keepalives_count=3"}) {
    const std::string key(parameter.substr(0, parameter.find('=') + 1));
    if (uri.find(key) != std::string::npos) continue;
    uri += uri.find('?') == std::string::npos ? '?' : '&';
    uri += parameter;
  }
  return uri;
}
}  // namespace

PgDatabase::PgDatabase(const std::string& uri)
    : uri_(withTimeouts(uri)), session_(std::make_unique<Session>(uri_)) {
  applySettings();
}

PgDatabase::~PgDatabase() { statements_.clear(); }

void PgDatabase::applySettings() {
  session_->runner.exec("SET client_min_messages = warning");
  if (read_only_) session_->runner.exec("SET default_transaction_read_only = on");
  // A new connection has no statement timeout: guarded() sends the one in force with the next statement.
  timeout_pending_ = statement_timeout_ms_ != 0;
}

void PgDatabase::setReadOnly() {
  read_only_ = true;
  exec("SET default_transaction_read_only = on");
}

void PgDatabase::ensureConnected() {
  if (!broken_) return;
  if (in_transaction_) {
    throw pqxx::broken_connection("the connection to PostgreSQL was lost inside a transaction; it is rolled back");
  }
  const auto now = std::chrono::steady_clock::now();
  if (now - last_attempt_ < kReconnectInterval) {
    throw pqxx::broken_connection("no connection to PostgreSQL (" + locationForLog(uri_) +
                                  "); the next attempt is at most 1 s away");
  }
  last_attempt_ = now;
  session_.reset();
  try {
    session_ = std::make_unique<Session>(uri_);
    applySettings();
  } catch (const std::exception& error) {
    session_.reset();
    log(LogLevel::warn, "database_reconnect_failed", {{"database", locationForLog(uri_)}, {"error", error.what()}});
    throw pqxx::broken_connection(std::string("cannot reconnect to PostgreSQL: ") + error.what());
  }
  broken_ = false;
  ++connection_epoch_;
  log(LogLevel::info, "database_reconnected", {{"database", locationForLog(uri_)}});
}

template <class F>
auto PgDatabase::guarded(F&& run) {
  ensureConnected();
  try {
    if (timeout_pending_) {
      session_->runner.exec("SET statement_timeout = " + std::to_string(statement_timeout_ms_));
      timeout_pending_ = false;
    }
    return run();
  } catch (const pqxx::broken_connection& error) {
    lost(error.what());
    throw;
  } catch (const pqxx::failure& error) {
    if (!connectionGone(error)) throw;
    lost(error.what());
    throw pqxx::broken_connection(error.what());
  }
}

bool PgDatabase::connectionGone(const pqxx::failure& error) const {
  // libpqxx 6.4 reports a server that went away during a statement as an sql_error ("server closed the connection
  // unexpectedly") without an SQLSTATE: every error the server itself sends has one. Class 08 (connection
  // exception) and 57P01-57P03 (the server shutting down, crashed, or not yet accepting) end the session too.
  if (const auto* sql = dynamic_cast<const pqxx::sql_error*>(&error)) {
    const std::string& state = sql->sqlstate();
    return state.empty() || state.starts_with("08") || state == "57P01" || state == "57P02" || state == "57P03";
  }
  return !session_->connection.is_open();
}

void PgDatabase::lost(const std::string& reason) {
  if (!broken_) {
    log(LogLevel::warn, "database_connection_lost",
        {{"database", locationForLog(uri_)}, {"in_transaction", in_transaction_}, {"error", reason}});
  }
  broken_ = true;
  last_attempt_ = {};
}

void PgDatabase::exec(std::string_view sql) {
  guarded([&] { return session_->runner.exec(std::string(sql)); });
}

PgStatement& PgDatabase::cached(const std::string& sql) {
  auto& statement = statements_[sql];
  if (!statement) {
    statement = std::make_unique<PgStatement>(*this, toPostgresSql(sql));
    statement->name_ = "rams_" + std::to_string(prepared_++);
  }
  statement->reset();
  return *statement;
}

void PgDatabase::prepareOnConnection(PgStatement& statement) {
  if (statement.epoch_ == connection_epoch_) return;
  session_->connection.prepare(statement.name_, statement.sql_);
  statement.epoch_ = connection_epoch_;
}

int64_t PgDatabase::lastInsertId() {
  return guarded([&] { return session_->runner.exec("SELECT lastval()")[0][0].as<int64_t>(); });
}

namespace {
// Text parameters as libpq takes them (a null pointer: NULL).
std::vector<const char*> parameterValues(const std::vector<std::optional<std::string>>& params) {
  std::vector<const char*> values;
  values.reserve(params.size());
  for (const auto& param : params) values.push_back(param ? param->c_str() : nullptr);
  return values;
}
}  // namespace

pqxx::result PgDatabase::query(const std::string& sql, const std::vector<std::optional<std::string>>& params) {
  return guarded([&] {
    const auto values = parameterValues(params);
    pqxx::result result = session_->runner.exec_params(sql, pqxx::prepare::make_dynamic_params(values));
    changes_ = static_cast<int64_t>(result.affected_rows());
    return result;
  });
}

pqxx::result PgDatabase::queryPrepared(PgStatement& statement) {
  return guarded([&] {
    prepareOnConnection(statement);
    const auto values = parameterValues(statement.params_);
    pqxx::result result = session_->runner.exec_prepared(statement.name_, pqxx::prepare::make_dynamic_params(values));
    changes_ = static_cast<int64_t>(result.affected_rows());
    return result;
  });
}

void PgDatabase::copy(const std::string& table, const std::vector<std::string>& columns,
                      const std::function<void(pqxx::stream_to&)>& rows) {
  guarded([&] {
    pqxx::stream_to stream(session_->runner, table, columns);
    rows(stream);
    stream.complete();
    return 0;
  });
}

void PgDatabase::setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline) {
  int64_t ms = 0;
  if (deadline) {
    ms = std::max<int64_t>(1, std::chrono::duration_cast<std::chrono::milliseconds>(
                                  *deadline - std::chrono::steady_clock::now()).count());
  }
  // Sent with the next statement: a lease of a reader whose database is away still starts, and its first statement
  // says why it cannot run.
  if (ms != statement_timeout_ms_) timeout_pending_ = true;
  statement_timeout_ms_ = ms;
}

void PgDatabase::begin() {
  exec("BEGIN");
  in_transaction_ = true;
  new_days_.clear();
}

void PgDatabase::commit() {
  exec("COMMIT");
  in_transaction_ = false;
  days_.insert(new_days_.begin(), new_days_.end());
  new_days_.clear();
}

void PgDatabase::rollback() {
  const bool open = in_transaction_;
  in_transaction_ = false;
  new_days_.clear();
  // A lost connection took its transaction with it; the next statement connects again.
  if (open && !broken_) exec("ROLLBACK");
}

int64_t dayOf(int64_t t_ns) { return t_ns >= 0 ? t_ns / kDayNs : -((-t_ns + kDayNs - 1) / kDayNs); }

std::string dayPartition(int64_t day) {
  return day >= 0 ? "measurements_d" + std::to_string(day) : "measurements_dm" + std::to_string(-day);
}

void PgDatabase::ensureDays(int64_t first_day, int64_t last_day) {
  for (int64_t day = first_day; day <= last_day; ++day) {
    if (days_.count(day) || new_days_.count(day)) continue;
    // In a savepoint of its own: another instance making the same day at the same moment is no error here.
    exec("SAVEPOINT day");
    try {
      exec("CREATE TABLE IF NOT EXISTS " + dayPartition(day) + " PARTITION OF measurements FOR VALUES FROM (" +
           std::to_string(day * kDayNs) + ") TO (" + std::to_string((day + 1) * kDayNs) + ")");
      exec("RELEASE day");
    } catch (const pqxx::sql_error& error) {
      exec("ROLLBACK TO day");
      exec("RELEASE day");
      if (error.sqlstate() != "42P07" && error.sqlstate() != "23505") throw;  // duplicate_table, unique_violation
    }
    new_days_.insert(day);
  }
}

namespace {
// A number as PostgreSQL's input reads it (array elements, COPY text fields): std::to_chars writes the shortest
// text that reads back as the same value (float8 input is exact), and needs no escaping.
template <class T>
void appendNumber(std::string& out, T value) {
  if constexpr (std::is_floating_point_v<T>) {
    if (std::isnan(value)) {  // to_chars may write "-nan", which float8 input refuses
      out += "NaN";
      return;
    }
  }
  char text[32];
  out.append(text, std::to_chars(text, text + sizeof text, value).ptr);
}

template <class C>
std::string arrayLiteral(const C& values) {
  std::string out = "{";
  out.reserve(values.size() * 12 + 2);
  for (const auto value : values) {
    appendNumber(out, value);
    out += ',';
  }
  if (out.size() > 1) out.pop_back();
  out += '}';
  return out;
}

template <class C>
std::string integerArray(const C& values) {
  std::string out = "{";
  for (const auto value : values) {
    appendNumber(out, static_cast<int64_t>(value));
    out += ',';
  }
  if (out.size() > 1) out.pop_back();
  out += '}';
  return out;
}
}  // namespace

std::string pgArray(const std::vector<int64_t>& values) { return arrayLiteral(values); }
std::string pgArray(const std::vector<double>& values) { return arrayLiteral(values); }

std::string pgNumber(int64_t value) {
  std::string text;
  appendNumber(text, value);
  return text;
}
std::string pgNumber(double value) {
  std::string text;
  appendNumber(text, value);
  return text;
}

namespace {
// One COPY of the batch's rows, each field's text made by pgNumber: the stream's own formatting of numbers (pqxx's
// to_string: printf with 17 significant digits, multi-precision arithmetic for every double) was the largest part
// of the writer thread's CPU time (bench/scale/README.md).
void copyRows(PgDatabase& db, int64_t device_id, const proto::json::MeasurementColumns& columns) {
  db.copy("measurements", {"device_id", "t_ns", "angle_rad", "sigma_rad", "stationary", "bias_radps", "status"},
          [&](pqxx::stream_to& stream) {
            const std::string device = pgNumber(device_id);
            for (size_t i = 0; i < columns.size(); ++i) {
              stream << std::make_tuple(device, pgNumber(columns.t_ns[i]), pgNumber(columns.angle_rad[i]),
                                        pgNumber(columns.sigma_rad[i]), pgNumber(int64_t{columns.stationary[i]}),
                                        pgNumber(columns.bias_radps[i]), pgNumber(int64_t{columns.status[i]}));
            }
          });
}
}  // namespace

std::vector<std::pair<int64_t, double>> insertMeasurements(PgDatabase& db, int64_t device_id,
                                                           const proto::json::MeasurementColumns& columns,
                                                           bool rows_in_range) {
  std::vector<std::pair<int64_t, double>> stored;
  if (columns.size() == 0) return stored;
  const auto [lo, hi] = std::minmax_element(columns.t_ns.begin(), columns.t_ns.end());
  db.ensureDays(dayOf(*lo), dayOf(*hi));
  // The usual batch: times strictly increasing, none in a stored range. COPY is the fastest way in, and nothing
  // can conflict: the caller holds the device's row FOR UPDATE, and every writer of the device's rows takes that
  // lock first. (The range test ran as the lock was taken; should another instance have stored rows in the range
  // while this one waited for it, the COPY fails on the primary key, the writer's savepoint undoes the job, and the
  // gateway's resend comes this way with rows_in_range set.) Anything else takes the INSERT that skips stored rows.
  if (!rows_in_range &&
      std::adjacent_find(columns.t_ns.begin(), columns.t_ns.end(), std::greater_equal<>()) == columns.t_ns.end()) {
    copyRows(db, device_id, columns);
    stored.reserve(columns.size());
    for (size_t i = 0; i < columns.size(); ++i) stored.emplace_back(columns.t_ns[i], columns.angle_rad[i]);
    return stored;
  }
  auto& insert = db.cached(
      "INSERT INTO measurements(device_id, t_ns, angle_rad, sigma_rad, stationary, bias_radps, status) "
      "SELECT ?1, * FROM unnest(?2::bigint[], ?3::float8[], ?4::float8[], ?5::bigint[], ?6::float8[], ?7::bigint[]) "
      "ON CONFLICT DO NOTHING RETURNING t_ns");
  insert.bind(1, device_id).bind(2, arrayLiteral(columns.t_ns)).bind(3, arrayLiteral(columns.angle_rad));
  insert.bind(4, arrayLiteral(columns.sigma_rad)).bind(5, integerArray(columns.stationary));
  insert.bind(6, arrayLiteral(columns.bias_radps)).bind(7, integerArray(columns.status));
  // RETURNING does not promise an order: walk the batch, so summaries see the rows as SQLite's loop does.
  std::unordered_map<int64_t, bool> inserted;
  while (insert.step()) inserted.emplace(insert.columnInt(0), true);
  insert.reset();
  stored.reserve(inserted.size());
  for (size_t i = 0; i < columns.size(); ++i) {
    const auto found = inserted.find(columns.t_ns[i]);
    if (found == inserted.end() || !found->second) continue;
    found->second = false;  // a later sample with the same t_ns was the duplicate
    stored.emplace_back(columns.t_ns[i], columns.angle_rad[i]);
  }
  return stored;
}

std::pair<int64_t, int64_t> dropDaysBefore(PgDatabase& db, int64_t cutoff_ns) {
  const pqxx::result children = db.query(
      "SELECT c.relname FROM pg_inherits i JOIN pg_class c ON c.oid = i.inhrelid "
      "WHERE i.inhparent = 'measurements'::regclass");
  int64_t removed = 0;
  int64_t dropped_until = std::numeric_limits<int64_t>::min();
  for (const auto& child : children) {
    const std::string name = child[0].as<std::string>();
    constexpr std::string_view kPrefix = "measurements_d";
    if (!std::string_view(name).starts_with(kPrefix)) continue;
    std::string_view digits = std::string_view(name).substr(kPrefix.size());
    const bool negative = digits.starts_with('m');
    if (negative) digits.remove_prefix(1);
    int64_t day = 0;
    if (std::from_chars(digits.data(), digits.data() + digits.size(), day).ec != std::errc()) continue;
    if (negative) day = -day;
    const int64_t end = (day + 1) * kDayNs;
    if (end > cutoff_ns) continue;
    removed += db.query("SELECT count(*) FROM " + name)[0][0].as<int64_t>();
    db.exec("DROP TABLE " + name);
    db.forgetDay(day);
    dropped_until = std::max(dropped_until, end);
  }
  return {removed, dropped_until};
}

}  // namespace rams::server
