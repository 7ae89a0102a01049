// Both backends' operations (sql_store.hpp) and SQLite's transactions.
#include "sql_store.hpp"

namespace rams::server {

SqliteStore::SqliteStore(const std::string& path, Mode mode)
    : SqlStore(path, mode == Mode::writer ? Database::Mode::read_write : Database::Mode::read_only) {
  configureConnection(db_, mode == Mode::writer);
}

void SqliteStore::begin() { db_.exec("BEGIN IMMEDIATE"); }
void SqliteStore::commit() { db_.exec("COMMIT"); }
void SqliteStore::rollback() { db_.exec("ROLLBACK"); }
void SqliteStore::savepoint() { db_.exec("SAVEPOINT job"); }
void SqliteStore::releaseSavepoint() { db_.exec("RELEASE job"); }
void SqliteStore::rollbackSavepoint() {
  db_.exec("ROLLBACK TO job");
  db_.exec("RELEASE job");
}
void SqliteStore::idle() { checkpointPassive(db_); }
void SqliteStore::setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline) {
  db_.setDeadline(deadline);
}

template <class Db>
int64_t SqlStore<Db>::ensureDevice(const std::string& serial, int64_t now_ns) {
  return writing([&] { return store::ensureDevice(db_, serial, now_ns); });
}
template <class Db>
BatchOutcome SqlStore<Db>::writeBatch(const std::string& serial, int64_t seq, const MeasurementColumns& columns,
                                     int64_t now_ns, const std::string& gateway_id) {
  return writing([&] { return store::writeBatch(db_, serial, seq, columns, now_ns, gateway_id); });
}
template <class Db>
void SqlStore<Db>::deviceHello(const std::string& serial, const std::string& firmware, const nlohmann::json& info,
                              const std::string& gateway_id, int64_t now_ns) {
  writing([&] { store::deviceHello(db_, serial, firmware, info, gateway_id, now_ns); });
}
template <class Db>
void SqlStore<Db>::deviceSeen(const std::string& serial, const std::string& gateway_id, int64_t now_ns) {
  writing([&] { store::deviceSeen(db_, serial, gateway_id, now_ns); });
}
template <class Db>
bool SqlStore<Db>::renameDevice(const std::string& serial, const std::string& name) {
  return writing([&] { return store::renameDevice(db_, serial, name); });
}
template <class Db>
bool SqlStore<Db>::setPositiveDirection(const std::string& serial, const std::string& label) {
  return writing([&] { return store::setPositiveDirection(db_, serial, label); });
}
template <class Db>
bool SqlStore<Db>::followZero(const std::string& serial, const std::optional<std::array<double, 3>>& reference,
                             const std::string& source, int64_t t_ns) {
  return writing([&] { return store::followZero(db_, serial, reference, source, t_ns); });
}
template <class Db>
int64_t SqlStore<Db>::recordCalibration(const std::string& serial, std::optional<int64_t> command_id,
                                       const std::string& triggered_by, const std::string& state,
                                       const nlohmann::json& result, int64_t t_ns) {
  return writing([&] { return store::recordCalibration(db_, serial, command_id, triggered_by, state, result, t_ns); });
}
template <class Db>
void SqlStore<Db>::clearProposal(const std::string& serial) {
  writing([&] { store::clearProposal(db_, serial); });
}
template <class Db>
int64_t SqlStore<Db>::insertEvent(const std::optional<std::string>& serial, const std::string& kind,
                                 const nlohmann::json& detail, int64_t t_ns) {
  return writing([&] { return store::insertEvent(db_, serial, kind, detail, t_ns); });
}
template <class Db>
int64_t SqlStore<Db>::insertCommand(const std::string& serial, const std::string& kind, const nlohmann::json& args,
                                   const std::string& requested_by, int64_t timeout_ms, int64_t now_ns) {
  return writing([&] { return store::insertCommand(db_, serial, kind, args, requested_by, timeout_ms, now_ns); });
}
template <class Db>
void SqlStore<Db>::updateCommand(int64_t id, const std::string& state, const std::string& code,
                                const std::string& message, int64_t now_ns) {
  writing([&] { store::updateCommand(db_, id, state, code, message, now_ns); });
}
template <class Db>
int64_t SqlStore<Db>::insertCalibration(const std::string& serial, std::optional<int64_t> command_id,
                                       const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns) {
  return writing([&] { return store::insertCalibration(db_, serial, command_id, triggered_by, result, t_ns); });
}
template <class Db>
int64_t SqlStore<Db>::createTest(const nlohmann::json& body, int64_t now_ns) {
  return writing([&] { return store::createTest(db_, body, now_ns); });
}
template <class Db>
bool SqlStore<Db>::stopTest(int64_t id, int64_t now_ns) {
  return writing([&] { return store::stopTest(db_, id, now_ns); });
}
template <class Db>
bool SqlStore<Db>::deleteTest(int64_t id) {
  return writing([&] { return store::deleteTest(db_, id); });
}
template <class Db>
int64_t SqlStore<Db>::applyRetention(int64_t cutoff_ns) {
  return writing([&] { return store::applyRetention(db_, cutoff_ns); });
}
template <class Db>
int64_t SqlStore<Db>::addToken(const std::string& name, Role role, std::string_view token, int64_t now_ns) {
  return writing([&] { return store::addToken(db_, name, role, token, now_ns); });
}
template <class Db>
bool SqlStore<Db>::revokeToken(int64_t id) {
  return writing([&] { return store::revokeToken(db_, id); });
}
template <class Db>
bool SqlStore<Db>::releaseDevice(const std::string& serial) {
  return writing([&] { return store::releaseDevice(db_, serial); });
}
template <class Db>
limits::StoredLimits SqlStore<Db>::setLimits(const std::string& serial, std::optional<int64_t> test_id,
                                            const limits::Limits& values, const std::string& who, int64_t now_ns) {
  return writing([&] { return limits::set(db_, serial, test_id, values, who, now_ns); });
}
template <class Db>
bool SqlStore<Db>::removeLimits(const std::string& serial, std::optional<int64_t> test_id, const std::string& who,
                               int64_t now_ns) {
  return writing([&] { return limits::remove(db_, serial, test_id, who, now_ns); });
}
template <class Db>
std::optional<bool> SqlStore<Db>::acknowledge(int64_t event_id, const std::string& who, int64_t now_ns) {
  return writing([&] { return limits::acknowledge(db_, event_id, who, now_ns); });
}
template <class Db>
void SqlStore<Db>::checkStale(int64_t now_ns, int64_t stale_ns) {
  writing([&] { limits::checkStale(db_, now_ns, stale_ns); });
}
template <class Db>
std::optional<TokenInfo> SqlStore<Db>::findToken(std::string_view token) { return store::findToken(db_, token); }
template <class Db>
std::vector<TokenRow> SqlStore<Db>::listTokens() { return store::listTokens(db_); }
template <class Db>
std::vector<DeviceRow> SqlStore<Db>::listDevices() { return store::listDevices(db_); }
template <class Db>
std::optional<DeviceRow> SqlStore<Db>::device(const std::string& serial) { return store::device(db_, serial); }
template <class Db>
std::vector<proto::json::CommittedSeq> SqlStore<Db>::committedFor(const std::string& gateway_id) {
  return store::committedFor(db_, gateway_id);
}
template <class Db>
std::optional<std::string> SqlStore<Db>::commandRequester(int64_t id) { return store::commandRequester(db_, id); }
template <class Db>
std::optional<int64_t> SqlStore<Db>::deviceId(const std::string& serial) { return store::deviceId(db_, serial); }
template <class Db>
std::vector<TestRow> SqlStore<Db>::listTests(const store::TestFilter& filter) { return store::listTests(db_, filter); }
template <class Db>
std::optional<TestRow> SqlStore<Db>::test(int64_t id) { return store::test(db_, id); }
template <class Db>
std::optional<CommandRow> SqlStore<Db>::command(int64_t id) { return store::command(db_, id); }
template <class Db>
std::vector<CommandRow> SqlStore<Db>::listCommands(const std::optional<std::string>& serial, int64_t limit) {
  return store::listCommands(db_, serial, limit);
}
template <class Db>
std::vector<CalibrationRow> SqlStore<Db>::listCalibrations(const std::string& serial, int64_t limit) {
  return store::listCalibrations(db_, serial, limit);
}
template <class Db>
std::vector<EventRow> SqlStore<Db>::listEvents(const std::optional<std::string>& serial, int64_t limit) {
  return store::listEvents(db_, serial, limit);
}
template <class Db>
Series SqlStore<Db>::measurements(int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points) {
  return store::measurements(db_, device_id, from_ns, to_ns, max_points);
}
template <class Db>
bool SqlStore<Db>::forEachMeasurement(int64_t device_id, int64_t from_ns, int64_t to_ns,
                                     const std::function<bool(const MeasurementRow&)>& row) {
  return store::forEachMeasurement(db_, device_id, from_ns, to_ns, row);
}
template <class Db>
void SqlStore<Db>::ping() { store::ping(db_); }
template <class Db>
std::optional<limits::StoredLimits> SqlStore<Db>::limits(const std::string& serial, std::optional<int64_t> test_id) {
  return limits::get(db_, serial, test_id);
}
template <class Db>
std::vector<limits::AuditRow> SqlStore<Db>::auditList(int64_t limit) { return limits::auditList(db_, limit); }

template class SqlStore<Database>;
template class SqlStore<PgDatabase>;

}  // namespace rams::server
