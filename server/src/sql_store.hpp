// The part of both backends of Store (storage.hpp) that is the same: each operation is the store's function
// (store.hpp, limits.hpp) on the backend's connection, Db (Database: SQLite; PgDatabase: PostgreSQL). Writes made
// outside the writer's transaction (maintenance commands, tests) commit one by one: on SQLite each statement, on
// PostgreSQL each operation in a transaction of its own (its statements together, as in the writer).
#pragma once
#include <type_traits>
#include <utility>

#include "rams/server/pg_database.hpp"
#include "rams/server/sqlite.hpp"
#include "storage.hpp"

namespace rams::server {

template <class Db>
class SqlStore : public Store {
 public:
  template <class... Args>
  explicit SqlStore(Args&&... args) : db_(std::forward<Args>(args)...) {}
  Db& database() { return db_; }

  int64_t ensureDevice(const std::string& serial, int64_t now_ns) override;
  BatchOutcome writeBatch(const std::string& serial, int64_t seq, const MeasurementColumns& columns, int64_t now_ns,
                          const std::string& gateway_id = "") override;
  void deviceHello(const std::string& serial, const std::string& firmware, const nlohmann::json& info, const std::string& gateway_id, int64_t now_ns) override;
  void deviceSeen(const std::string& serial, const std::string& gateway_id, int64_t now_ns) override;
  bool renameDevice(const std::string& serial, const std::string& name) override;
  bool setPositiveDirection(const std::string& serial, const std::string& label) override;
  bool followZero(const std::string& serial, const std::optional<std::array<double, 3>>& reference, const std::string& source, int64_t t_ns) override;
  int64_t recordCalibration(const std::string& serial, std::optional<int64_t> command_id, const std::string& triggered_by, const std::string& state, const nlohmann::json& result, int64_t t_ns) override;
  void clearProposal(const std::string& serial) override;
  int64_t insertEvent(const std::optional<std::string>& serial, const std::string& kind, const nlohmann::json& detail, int64_t t_ns) override;
  int64_t insertCommand(const std::string& serial, const std::string& kind, const nlohmann::json& args, const std::string& requested_by, int64_t timeout_ms, int64_t now_ns) override;
  void updateCommand(int64_t id, const std::string& state, const std::string& code, const std::string& message, int64_t now_ns) override;
  int64_t insertCalibration(const std::string& serial, std::optional<int64_t> command_id, const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns) override;
  int64_t createTest(const nlohmann::json& body, int64_t now_ns) override;
  bool stopTest(int64_t id, int64_t now_ns) override;
  bool deleteTest(int64_t id) override;
  int64_t applyRetention(int64_t cutoff_ns) override;
  int64_t addToken(const std::string& name, Role role, std::string_view token, int64_t now_ns) override;
  bool revokeToken(int64_t id) override;
  bool releaseDevice(const std::string& serial) override;
  limits::StoredLimits setLimits(const std::string& serial, std::optional<int64_t> test_id, const limits::Limits& limits, const std::string& who, int64_t now_ns) override;
  bool removeLimits(const std::string& serial, std::optional<int64_t> test_id, const std::string& who, int64_t now_ns) override;
  std::optional<bool> acknowledge(int64_t event_id, const std::string& who, int64_t now_ns) override;
  void checkStale(int64_t now_ns, int64_t stale_ns) override;
  std::optional<TokenInfo> findToken(std::string_view token) override;
  std::vector<TokenRow> listTokens() override;
  std::vector<DeviceRow> listDevices() override;
  std::optional<DeviceRow> device(const std::string& serial) override;
  std::vector<proto::json::CommittedSeq> committedFor(const std::string& gateway_id) override;
  std::optional<std::string> commandRequester(int64_t id) override;
  std::optional<int64_t> deviceId(const std::string& serial) override;
  std::vector<TestRow> listTests(const store::TestFilter& filter) override;
  std::optional<TestRow> test(int64_t id) override;
  std::optional<CommandRow> command(int64_t id) override;
  std::vector<CommandRow> listCommands(const std::optional<std::string>& serial, int64_t limit) override;
  std::vector<CalibrationRow> listCalibrations(const std::string& serial, int64_t limit) override;
  std::vector<EventRow> listEvents(const std::optional<std::string>& serial, int64_t limit) override;
  Series measurements(int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points) override;
  bool forEachMeasurement(int64_t device_id, int64_t from_ns, int64_t to_ns, const std::function<bool(const MeasurementRow&)>& row) override;
  void ping() override;
  std::optional<limits::StoredLimits> limits(const std::string& serial, std::optional<int64_t> test_id) override;
  std::vector<limits::AuditRow> auditList(int64_t limit) override;

 protected:
  template <class F>
  auto writing(F&& operation) {
    if constexpr (Db::kPostgres) {
      if (!db_.inTransaction()) {
        db_.begin();
        try {
          if constexpr (std::is_void_v<decltype(operation())>) {
            operation();
            db_.commit();
            return;
          } else {
            auto result = operation();
            db_.commit();
            return result;
          }
        } catch (...) {
          db_.rollback();
          throw;
        }
      }
    }
    return operation();
  }

  Db db_;
};

extern template class SqlStore<Database>;
extern template class SqlStore<PgDatabase>;

// SQLite: the writer's transactions are BEGIN IMMEDIATE ... COMMIT with a savepoint per job; readers are
// query_only connections; a quiet writer checkpoints the WAL.
class SqliteStore final : public SqlStore<Database> {
 public:
  SqliteStore(const std::string& path, Mode mode);
  void begin() override;
  void commit() override;
  void rollback() override;
  void savepoint() override;
  void releaseSavepoint() override;
  void rollbackSavepoint() override;
  void idle() override;
  void setDeadline(std::optional<std::chrono::steady_clock::time_point> deadline) override;
};

}  // namespace rams::server
