#include <array>
#include <string>

#include "rams/server/store.hpp"

namespace rams::server {

namespace {
// Migration N takes the schema from user_version N to N+1. Append only; never edit a released migration.
constexpr std::array<const char*, kSchemaVersion> kMigrations = {
    R"sql(
CREATE TABLE devices (
  id INTEGER PRIMARY KEY,
  serial TEXT NOT NULL UNIQUE,
  name TEXT NOT NULL DEFAULT '',
  firmware TEXT NOT NULL DEFAULT '',
  info TEXT NOT NULL DEFAULT '{}',          -- last device_hello (chips, rates, axis, zero) as JSON
  gateway_id TEXT NOT NULL DEFAULT '',
  first_seen_ns INTEGER NOT NULL,
  last_seen_ns INTEGER NOT NULL,
  last_batch_seq INTEGER NOT NULL DEFAULT -1  -- highest batch sequence committed (exactly-once ingest)
);
CREATE TABLE measurements (
  device_id INTEGER NOT NULL,
  t_ns INTEGER NOT NULL,
  angle_rad REAL NOT NULL,
  sigma_rad REAL NOT NULL,
  stationary INTEGER NOT NULL,
  bias_radps REAL NOT NULL,
  status INTEGER NOT NULL,
  PRIMARY KEY (device_id, t_ns)
) WITHOUT ROWID;
-- min/max of the angle per device and time bucket, two levels (100 ms and 10 s), for downsampled history.
CREATE TABLE measurement_summary (
  device_id INTEGER NOT NULL,
  level_ns INTEGER NOT NULL,
  bucket_ns INTEGER NOT NULL,
  n INTEGER NOT NULL,
  min_angle REAL NOT NULL,
  min_t_ns INTEGER NOT NULL,
  max_angle REAL NOT NULL,
  max_t_ns INTEGER NOT NULL,
  PRIMARY KEY (device_id, level_ns, bucket_ns)
) WITHOUT ROWID;
CREATE TABLE tests (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  aircraft TEXT NOT NULL DEFAULT '',
  operator TEXT NOT NULL DEFAULT '',
  notes TEXT NOT NULL DEFAULT '',
  start_ns INTEGER NOT NULL,
  stop_ns INTEGER,
  created_ns INTEGER NOT NULL
);
CREATE TABLE test_surfaces (
  test_id INTEGER NOT NULL REFERENCES tests(id) ON DELETE CASCADE,
  device_serial TEXT NOT NULL,
  surface TEXT NOT NULL DEFAULT '',
  PRIMARY KEY (test_id, device_serial)
) WITHOUT ROWID;
CREATE INDEX test_surfaces_device ON test_surfaces(device_serial);
CREATE TABLE calibrations (
  id INTEGER PRIMARY KEY,
  device_id INTEGER NOT NULL,
  command_id INTEGER,
  triggered_by TEXT NOT NULL,
  t_ns INTEGER NOT NULL,
  ok INTEGER NOT NULL,
  quality REAL,
  axis TEXT,                -- JSON [x, y, z], unit vector v in the IMU frame B
  result TEXT NOT NULL      -- the full calibration_result message as JSON
);
CREATE INDEX calibrations_device ON calibrations(device_id, t_ns);
CREATE TABLE commands (
  id INTEGER PRIMARY KEY,
  device_serial TEXT NOT NULL,
  kind TEXT NOT NULL,
  args TEXT NOT NULL,
  requested_by TEXT NOT NULL,
  timeout_ms INTEGER NOT NULL,
  state TEXT NOT NULL,      -- pending, sent, acknowledged, done, failed, timed_out
  code TEXT NOT NULL DEFAULT '',
  message TEXT NOT NULL DEFAULT '',
  created_ns INTEGER NOT NULL,
  updated_ns INTEGER NOT NULL
);
CREATE INDEX commands_device ON commands(device_serial, id);
CREATE TABLE events (
  id INTEGER PRIMARY KEY,
  device_serial TEXT,
  kind TEXT NOT NULL,
  detail TEXT NOT NULL,
  t_ns INTEGER NOT NULL
);
CREATE INDEX events_device ON events(device_serial, t_ns);
CREATE INDEX events_time ON events(t_ns);
CREATE TABLE tokens (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  role TEXT NOT NULL,       -- viewer, operator, admin, gateway
  sha256 TEXT NOT NULL UNIQUE,
  created_ns INTEGER NOT NULL,
  revoked INTEGER NOT NULL DEFAULT 0
);
)sql",
    // v2: a gateway keeps an event until the server has acknowledged the batch after it, so after a reconnect the
    // same event (same device, kind, time and detail) can arrive again: keep one.
    R"sql(
DELETE FROM events WHERE id NOT IN (SELECT min(id) FROM events GROUP BY device_serial, kind, t_ns, detail);
CREATE UNIQUE INDEX events_unique ON events(device_serial, kind, t_ns, detail);
)sql",
    // v3: what the operator must see to trust a reading: the positive direction in words, who set the zero and
    // when (the device only knows where), and the calibration result that waits for accept or discard.
    R"sql(
ALTER TABLE devices ADD COLUMN positive_direction TEXT NOT NULL DEFAULT '';
ALTER TABLE devices ADD COLUMN zero TEXT;       -- JSON {reference_mps2, source, set_ns, set_by}; NULL = no zero
ALTER TABLE devices ADD COLUMN proposal TEXT;   -- JSON of the pending calibration result; NULL = none waits
)sql",
    // v4: tokens are stored as SHA-256(salt || token) with a salt per token; older rows keep salt '' (plain SHA-256).
    R"sql(
ALTER TABLE tokens ADD COLUMN salt TEXT NOT NULL DEFAULT '';
)sql",
    // v5: travel limits per surface (test_id 0: the device's own; else a test's override), an acknowledgement on
    // each event (alarms), the audit trail of who changed a limit or acknowledged an alarm, and when the newest
    // batch of each device arrived (hellos and link status move last_seen_ns, not this).
    R"sql(
CREATE TABLE limits (
  device_serial TEXT NOT NULL,
  test_id INTEGER NOT NULL DEFAULT 0,
  min_rad REAL NOT NULL,
  max_rad REAL NOT NULL,
  tolerance_rad REAL NOT NULL DEFAULT 0,
  updated_ns INTEGER NOT NULL,
  updated_by TEXT NOT NULL,
  PRIMARY KEY (device_serial, test_id)
) WITHOUT ROWID;
ALTER TABLE devices ADD COLUMN last_batch_ns INTEGER;  -- server time of the newest stored batch (data_stale)
ALTER TABLE events ADD COLUMN acked_by TEXT;
ALTER TABLE events ADD COLUMN acked_ns INTEGER;
CREATE TABLE audit (
  id INTEGER PRIMARY KEY,
  t_ns INTEGER NOT NULL,
  who TEXT NOT NULL,
  action TEXT NOT NULL,
  target TEXT NOT NULL,
  before TEXT NOT NULL,
  after TEXT NOT NULL
);
)sql",
    // v6: a rate limit per surface, the highest allowed |d angle / dt| in rad/s (0: none).
    R"sql(
ALTER TABLE limits ADD COLUMN max_rate_radps REAL NOT NULL DEFAULT 0;
)sql",
    // v7: a batch's seq counts in its gateway's stream for the device (proto/README.md §2.1, "Exactly once"): a
    // device moved to another gateway starts a stream of its own. devices.last_batch_seq stays the seq of the
    // device's last stored batch, as its gateway numbered it.
    R"sql(
CREATE TABLE batch_streams (
  device_id INTEGER NOT NULL REFERENCES devices(id),
  gateway_id TEXT NOT NULL,
  last_batch_seq INTEGER NOT NULL,  -- every batch of the stream up to this seq is stored (exactly-once ingest)
  PRIMARY KEY (device_id, gateway_id)
) WITHOUT ROWID;
INSERT INTO batch_streams(device_id, gateway_id, last_batch_seq)
  SELECT id, gateway_id, last_batch_seq FROM devices WHERE last_batch_seq > 0;
)sql",
};
}  // namespace

void configureConnection(Database& db, bool writer) {
  if (writer) {
    db.exec("PRAGMA journal_mode=WAL");
    // NORMAL in WAL mode: a commit survives a process crash; only an OS crash/power loss can lose the last commits.
    db.exec("PRAGMA synchronous=NORMAL");
    db.exec("PRAGMA foreign_keys=ON");
    // The WAL is checkpointed every 256 pages (1 MiB) and cut back to 4 MiB when it restarts, so a server on a
    // small volume needs a few MB for it, not the 16 MB and more that 4000 pages took.
    db.exec("PRAGMA wal_autocheckpoint=256");
    db.exec("PRAGMA journal_size_limit=4194304");
  } else {
    db.exec("PRAGMA query_only=ON");
  }
  db.exec("PRAGMA cache_size=-16000");
}

void migrate(Database& db) {
  auto& version_query = db.cached("PRAGMA user_version");
  version_query.step();
  const int64_t version = version_query.columnInt(0);
  version_query.reset();
  if (version > kSchemaVersion) {
    throw SqliteError(SQLITE_ERROR, "database schema version " + std::to_string(version) +
                                        " is newer than this server understands (" + std::to_string(kSchemaVersion) +
                                        ")");
  }
  for (int64_t step = version; step < kSchemaVersion; ++step) {
    Transaction transaction(db);
    db.exec(kMigrations[static_cast<size_t>(step)]);
    db.exec("PRAGMA user_version=" + std::to_string(step + 1));
    transaction.commit();
  }
}

}  // namespace rams::server
