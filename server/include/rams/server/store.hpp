// The SQLite schema and every statement the server runs against its store (those of limits, alarms and audit in
// limits.hpp, the connection, transaction and backup calls in sqlite.hpp; PostgreSQL's schema and partitions in
// pg_schema.cpp and pg_database.hpp): no other code holds SQL. Each function runs on either backend's connection
// (Db: Database for SQLite, PgDatabase for PostgreSQL); where the two dialects differ, both texts are written at
// the statement (store::dialect). The server reaches them through Store (storage.hpp). Reads return typed rows;
// the REST answers are made from them (rest_json.hpp). Writes happen only on the writer thread (see writer.hpp);
// reads run on reader connections of their own, so queries never stall ingest (SQLite: WAL mode).
#pragma once
#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "rams/proto/json/messages.hpp"
#include "rams/server/pg_database.hpp"
#include "rams/server/sqlite.hpp"

namespace rams::server {

// Current schema version (PRAGMA user_version) after migrate().
inline constexpr int kSchemaVersion = 7;

// Width of the two summary levels that make long-range history queries cheap (UTC nanoseconds).
inline constexpr int64_t kSummaryFineNs = 100'000'000;     // 100 ms
inline constexpr int64_t kSummaryCoarseNs = 10'000'000'000;  // 10 s

// Opens (creating if needed) the database file with the pragmas the server relies on and applies migrations.
void configureConnection(Database& db, bool writer);
void migrate(Database& db);

// Columnar measurements exactly as they arrive in a measurement_batch (one row per sample).
using MeasurementColumns = proto::json::MeasurementColumns;

struct BatchOutcome {
  int64_t inserted = 0;     // rows written
  int64_t duplicates = 0;   // rows whose (device, t_ns) already existed
  bool duplicate_batch = false;  // the batch sequence number was already committed: nothing written
  // The batch is not the next one of its stream (a batch before it is missing): nothing written, so the
  // committed seq never steps over a batch the server does not have.
  bool gap = false;
  int64_t committed_seq = -1;    // highest batch sequence number committed for the stream afterwards
  // The first batch of a stream this database held nothing of came with this many seqs before it (its gateway
  // had them acknowledged, by a database that has lost them): recorded as a `batches_lost` event.
  int64_t lost_before = 0;
};

enum class Role { viewer = 0, operator_ = 1, admin = 2, gateway = 3 };
std::optional<Role> parseRole(std::string_view text);
std::string roleName(Role role);
// Role ranking for user tokens: admin ⊇ operator ⊇ viewer. Gateway tokens grant no user rights.
bool roleAllows(Role have, Role need);

struct TokenInfo {
  int64_t id;
  std::string name;
  Role role;
};

// A random 256-bit token, hex encoded ("rams_" + 64 hex digits). It is shown once; the server keeps
// SHA-256(salt || token) with a random 128-bit salt per token, so equal tokens never share a stored hash and a
// copied database gives no table to look tokens up in.
std::string newToken();
/// Hex SHA-256 of salt || token (an empty salt: the plain SHA-256 that tokens made before schema v4 are kept as).
std::string hashToken(std::string_view salt, std::string_view token);

// One row of the devices table. info, zero and proposal are JSON documents as the device described them.
struct DeviceRow {
  std::string serial, name, firmware;
  nlohmann::json info = nlohmann::json::object();  // the last hello's description: chip ids, rates, axis, zero, ...
  std::string gateway_id;  // the owning gateway ("" when released or never announced)
  int64_t first_seen_ns = 0, last_seen_ns = 0;
  int64_t last_batch_seq = 0;  // seq of the device's last stored batch, as its gateway numbered it
  std::string positive_direction;
  nlohmann::json zero;      // null when the device has no zero
  nlohmann::json proposal;  // the calibration result waiting to be accepted; null when none
  std::optional<std::array<double, 3>> axis;  // info.axis when it holds three numbers
  bool invert = false;                         // info.invert
};

// One row of the commands table; args is the JSON object the command was submitted with.
struct CommandRow {
  int64_t id = 0;
  std::string device, kind;
  nlohmann::json args = nlohmann::json::object();
  std::string requested_by;
  int64_t timeout_ms = 0;
  std::string state, code, message;  // state: the phase name (proto command_update)
  int64_t created_ns = 0, updated_ns = 0;
};

struct TestSurface {
  std::string device;
  std::string surface;  // the test's name for it ("" when none)
};

// One row of the tests table with its surfaces.
struct TestRow {
  int64_t id = 0;
  std::string name, aircraft, operator_name, notes;
  int64_t start_ns = 0;
  std::optional<int64_t> stop_ns;  // none while running
  int64_t created_ns = 0;
  std::vector<TestSurface> surfaces;  // by device serial
};

// One row of the calibrations table; result is the stored calibration_result (state, axis, quality, ...).
struct CalibrationRow {
  int64_t id = 0;
  std::string state;  // proposed | applied | rejected | discarded | expired (rows before states: applied/rejected)
  std::optional<int64_t> command_id;
  std::string triggered_by;
  int64_t t_ns = 0;
  bool ok = false;
  std::optional<double> quality;  // predicted 1-sigma direction error of the axis, rad
  nlohmann::json axis;            // null when none
  nlohmann::json result = nlohmann::json::object();
};

// One row of the events table; detail is the kind's JSON document (proto/README.md lists the kinds).
struct EventRow {
  int64_t id = 0;
  std::optional<std::string> device;  // none for server-wide events (storage)
  std::string kind;
  nlohmann::json detail = nlohmann::json::object();
  int64_t t_ns = 0;
  std::optional<std::string> acked_by;
  std::optional<int64_t> acked_ns;
};

// One row of the tokens table, without its hash.
struct TokenRow {
  int64_t id = 0;
  std::string name, role;
  int64_t created_ns = 0;
  bool revoked = false;
  bool salted = false;  // made since schema v4 (a salt of its own)
};

// A device's measurements in a span as store::measurements returns them: every row when there are at most
// max_points, else min and max of each bucket (only t_ns and angle_rad of columns are filled then).
struct Series {
  int64_t from_ns = 0, to_ns = 0, max_points = 0;
  bool downsampled = false;
  int64_t bucket_ns = 0;             // 0 when not downsampled
  std::optional<int64_t> origin_ns;  // when downsampled: bucket k covers [origin + k*width, origin + (k+1)*width)
  MeasurementColumns columns;
};

// One stored measurement, for walking a span row by row (CSV export).
struct MeasurementRow {
  int64_t t_ns = 0;
  double angle_rad = 0, sigma_rad = 0;
  int64_t stationary = 0;
  double bias_radps = 0;
  int64_t status = 0;
};

namespace store {

// The statement text of Db's dialect, where SQLite's and PostgreSQL's differ.
template <class Db>
constexpr const char* dialect(const char* sqlite, const char* postgres) {
  return Db::kPostgres ? postgres : sqlite;
}

// ---- writer side ----
template <class Db>
int64_t ensureDevice(Db& db, const std::string& serial, int64_t now_ns);
// gateway_id: the gateway the batch came from, recorded as the device's in the device update the batch makes
// anyway (what deviceSeen does, without its two statements); "" leaves it. A duplicate or a gap updates nothing.
template <class Db>
BatchOutcome writeBatch(Db& db, const std::string& serial, int64_t seq, const MeasurementColumns& columns,
                        int64_t now_ns, const std::string& gateway_id = "");
template <class Db>
void deviceHello(Db& db, const std::string& serial, const std::string& firmware, const nlohmann::json& info,
                 const std::string& gateway_id, int64_t now_ns);
template <class Db>
void deviceSeen(Db& db, const std::string& serial, const std::string& gateway_id, int64_t now_ns);
template <class Db>
bool renameDevice(Db& db, const std::string& serial, const std::string& name);
template <class Db>
bool setPositiveDirection(Db& db, const std::string& serial, const std::string& label);
/// Follows the zero the device reports in its hello (absent: no zero). A changed zero is attributed to the newest
/// server command that set one (zero or accept_calibration with reset_zero; for source calibration any
/// accept_calibration) finished since the last change, else (and always for source field_tool) to "field tool";
/// each change is stored as a zero_changed event. Returns true when the zero changed.
template <class Db>
bool followZero(Db& db, const std::string& serial, const std::optional<std::array<double, 3>>& reference,
                const std::string& source, int64_t t_ns);
/// Stores a calibration result: the calibrations row, a calibration_<state> event, and the device's pending
/// proposal (set by proposed, cleared by applied, discarded, expired). Only an applied result changes info.axis.
template <class Db>
int64_t recordCalibration(Db& db, const std::string& serial, std::optional<int64_t> command_id,
                          const std::string& triggered_by, const std::string& state, const nlohmann::json& result,
                          int64_t t_ns);
/// Clears a proposal the device no longer holds (its hello says none is pending).
template <class Db>
void clearProposal(Db& db, const std::string& serial);
/// Returns the new event's id, or 0 when the same event (device, kind, time, detail) is already stored.
template <class Db>
int64_t insertEvent(Db& db, const std::optional<std::string>& serial, const std::string& kind,
                    const nlohmann::json& detail, int64_t t_ns);
template <class Db>
int64_t insertCommand(Db& db, const std::string& serial, const std::string& kind, const nlohmann::json& args,
                      const std::string& requested_by, int64_t timeout_ms, int64_t now_ns);
template <class Db>
void updateCommand(Db& db, int64_t id, const std::string& state, const std::string& code,
                   const std::string& message, int64_t now_ns);
template <class Db>
int64_t insertCalibration(Db& db, const std::string& serial, std::optional<int64_t> command_id,
                          const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns);
template <class Db>
int64_t createTest(Db& db, const nlohmann::json& body, int64_t now_ns);
template <class Db>
bool stopTest(Db& db, int64_t id, int64_t now_ns);
template <class Db>
bool deleteTest(Db& db, int64_t id);
// Deletes measurements, summaries and events older than cutoff; returns measurement rows removed.
template <class Db>
int64_t applyRetention(Db& db, int64_t cutoff_ns);
/// Stores a salted hash of `token` (never the token).
template <class Db>
int64_t addToken(Db& db, const std::string& name, Role role, std::string_view token, int64_t now_ns);
template <class Db>
bool revokeToken(Db& db, int64_t id);
// Clears the device's owning gateway: the next gateway to announce it owns it.
template <class Db>
bool releaseDevice(Db& db, const std::string& serial);

// ---- reader side ----
template <class Db>
std::optional<TokenInfo> findToken(Db& db, std::string_view token);
template <class Db>
std::vector<TokenRow> listTokens(Db& db);
template <class Db>
std::vector<DeviceRow> listDevices(Db& db);
template <class Db>
std::optional<DeviceRow> device(Db& db, const std::string& serial);
// What the server holds of each device the gateway owns (seq > 0 only), for its welcome: the gateway trims its
// outbox to it.
template <class Db>
std::vector<proto::json::CommittedSeq> committedFor(Db& db, const std::string& gateway_id);
// Who asked for a command; nullopt when there is no such command.
template <class Db>
std::optional<std::string> commandRequester(Db& db, int64_t id);
template <class Db>
std::optional<int64_t> deviceId(Db& db, const std::string& serial);
struct TestFilter {
  std::optional<std::string> aircraft, operator_name, device, state;  // state: running|stopped
  std::optional<int64_t> from_ns, to_ns;  // tests overlapping this window
  int64_t limit = 100, offset = 0;
};
template <class Db>
std::vector<TestRow> listTests(Db& db, const TestFilter& filter);
template <class Db>
std::optional<TestRow> test(Db& db, int64_t id);
template <class Db>
std::optional<CommandRow> command(Db& db, int64_t id);
template <class Db>
std::vector<CommandRow> listCommands(Db& db, const std::optional<std::string>& serial, int64_t limit);
template <class Db>
std::vector<CalibrationRow> listCalibrations(Db& db, const std::string& serial, int64_t limit);
template <class Db>
std::vector<EventRow> listEvents(Db& db, const std::optional<std::string>& serial, int64_t limit);

// Measurements of one device in [from_ns, to_ns]. When more than max_points rows exist, returns min and max of
// each time bucket (exact, from the raw rows or the summary tables), at most max_points points in time order.
template <class Db>
Series measurements(Db& db, int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points);
// Calls row() for each measurement of the device in [from_ns, to_ns], in time order, until it returns false;
// returns true when every row was visited. The read ends before it returns.
template <class Db>
bool forEachMeasurement(Db& db, int64_t device_id, int64_t from_ns, int64_t to_ns,
                        const std::function<bool(const MeasurementRow&)>& row);
// A trivial read: throws when the database cannot be read at all (GET /healthz).
template <class Db>
void ping(Db& db);

}  // namespace store
}  // namespace rams::server
