// The server's storage behind one interface with two backends: SQLite, the embedded default (a file path; the
// statements of store.hpp and limits.hpp), and PostgreSQL (a libpq connection URI, postgresql://...; pg_store.cpp).
// A Store is one connection: the writer thread owns one (every write, inside the writer's transactions), each
// reader its own (queries never wait for ingest). The rows are the typed ones of store.hpp and limits.hpp.
#pragma once
#include <chrono>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rams/server/store.hpp"
#include "limits.hpp"

namespace rams::server {

// A location names its backend: "postgresql://..." or "postgres://..." (libpq URIs) is PostgreSQL, anything else
// a SQLite file path.
bool isPostgresLocation(std::string_view location);
// The location as a log may show it: a URI's password replaced by "***".
std::string locationForLog(std::string_view location);

class Store {
 public:
  enum class Mode { writer, reader };
  virtual ~Store() = default;

  // ---- the writer's transactions: one per group of jobs, a savepoint per job ----
  virtual void begin() = 0;
  virtual void commit() = 0;
  virtual void rollback() = 0;
  virtual void savepoint() = 0;
  virtual void releaseSavepoint() = 0;
  virtual void rollbackSavepoint() = 0;
  // The writer has been quiet for a while (SQLite: a passive WAL checkpoint). Never throws for a full disk.
  virtual void idle() {}
  // Statements still running at the deadline are cancelled (queryTimedOut() tells that error); nullopt: none.
  virtual void setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline) = 0;

  // ---- writer side (store.hpp documents each) ----
  virtual int64_t ensureDevice(const std::string& serial, int64_t now_ns) = 0;
  virtual BatchOutcome writeBatch(const std::string& serial, int64_t seq, const MeasurementColumns& columns,
                                  int64_t now_ns, const std::string& gateway_id = "") = 0;
  virtual void deviceHello(const std::string& serial, const std::string& firmware, const nlohmann::json& info,
                           const std::string& gateway_id, int64_t now_ns) = 0;
  virtual void deviceSeen(const std::string& serial, const std::string& gateway_id, int64_t now_ns) = 0;
  virtual bool renameDevice(const std::string& serial, const std::string& name) = 0;
  virtual bool setPositiveDirection(const std::string& serial, const std::string& label) = 0;
  virtual bool followZero(const std::string& serial, const std::optional<std::array<double, 3>>& reference,
                          const std::string& source, int64_t t_ns) = 0;
  virtual int64_t recordCalibration(const std::string& serial, std::optional<int64_t> command_id,
                                    const std::string& triggered_by, const std::string& state,
                                    const nlohmann::json& result, int64_t t_ns) = 0;
  virtual void clearProposal(const std::string& serial) = 0;
  virtual int64_t insertEvent(const std::optional<std::string>& serial, const std::string& kind,
                              const nlohmann::json& detail, int64_t t_ns) = 0;
  virtual int64_t insertCommand(const std::string& serial, const std::string& kind, const nlohmann::json& args,
                                const std::string& requested_by, int64_t timeout_ms, int64_t now_ns) = 0;
  virtual void updateCommand(int64_t id, const std::string& state, const std::string& code,
                             const std::string& message, int64_t now_ns) = 0;
  virtual int64_t insertCalibration(const std::string& serial, std::optional<int64_t> command_id,
                                    const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns) = 0;
  virtual int64_t createTest(const nlohmann::json& body, int64_t now_ns) = 0;
  virtual bool stopTest(int64_t id, int64_t now_ns) = 0;
  virtual bool deleteTest(int64_t id) = 0;
  // Removes measurements (SQLite: rows; PostgreSQL: whole UTC days, a day once all of it is older), their
  // summaries and events older than cutoff; returns the measurement rows removed.
  virtual int64_t applyRetention(int64_t cutoff_ns) = 0;
  virtual int64_t addToken(const std::string& name, Role role, std::string_view token, int64_t now_ns) = 0;
  virtual bool revokeToken(int64_t id) = 0;
  virtual bool releaseDevice(const std::string& serial) = 0;
  // Limits, alarms and audit (store_limits.hpp documents each).
  virtual limits::StoredLimits setLimits(const std::string& serial, std::optional<int64_t> test_id,
                                         const limits::Limits& limits, const std::string& who, int64_t now_ns) = 0;
  virtual bool removeLimits(const std::string& serial, std::optional<int64_t> test_id, const std::string& who,
                            int64_t now_ns) = 0;
  virtual std::optional<bool> acknowledge(int64_t event_id, const std::string& who, int64_t now_ns) = 0;
  virtual void checkStale(int64_t now_ns, int64_t stale_ns) = 0;

  // ---- reader side ----
  virtual std::optional<TokenInfo> findToken(std::string_view token) = 0;
  virtual std::vector<TokenRow> listTokens() = 0;
  virtual std::vector<DeviceRow> listDevices() = 0;
  virtual std::optional<DeviceRow> device(const std::string& serial) = 0;
  virtual std::vector<proto::json::CommittedSeq> committedFor(const std::string& gateway_id) = 0;
  virtual std::optional<std::string> commandRequester(int64_t id) = 0;
  virtual std::optional<int64_t> deviceId(const std::string& serial) = 0;
  virtual std::vector<TestRow> listTests(const store::TestFilter& filter) = 0;
  virtual std::optional<TestRow> test(int64_t id) = 0;
  virtual std::optional<CommandRow> command(int64_t id) = 0;
  virtual std::vector<CommandRow> listCommands(const std::optional<std::string>& serial, int64_t limit) = 0;
  virtual std::vector<CalibrationRow> listCalibrations(const std::string& serial, int64_t limit) = 0;
  virtual std::vector<EventRow> listEvents(const std::optional<std::string>& serial, int64_t limit) = 0;
  virtual Series measurements(int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points) = 0;
  virtual bool forEachMeasurement(int64_t device_id, int64_t from_ns, int64_t to_ns,
                                  const std::function<bool(const MeasurementRow&)>& row) = 0;
  virtual void ping() = 0;
  virtual std::optional<limits::StoredLimits> limits(const std::string& serial, std::optional<int64_t> test_id) = 0;
  virtual std::vector<limits::AuditRow> auditList(int64_t limit) = 0;
  /// What applies: the test's override ("test"), else the device's own ("device"), else none.
  limits::EffectiveLimits effectiveLimits(const std::string& serial, std::optional<int64_t> test_id);
};

// Brings the schema at location up to this version (creating the database when it is a new SQLite file); throws
// naming the location when it cannot be opened or its schema is newer than this server understands.
void migrateStore(const std::string& location);
// Opens one connection; the schema must already be migrated.
std::unique_ptr<Store> openStore(const std::string& location, Store::Mode mode);
// True when error is a statement cancelled by its Store's deadline (any backend).
bool queryTimedOut(const std::exception& error);
// True when error says the database server cannot be reached now (PostgreSQL: the connection is lost and could not
// be opened again yet); the Store connects again by itself. A SQLite file is never unreachable in this sense.
bool databaseUnreachable(const std::exception& error);
// How REST and /healthz begin the reason for such an error.
inline constexpr std::string_view kDatabaseUnreachable = "the database cannot be reached: ";

}  // namespace rams::server
