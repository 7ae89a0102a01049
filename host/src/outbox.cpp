// The gateway's durable outbox on SQLite (outbox.hpp). Over 400 lines: one schema, its migrations and every
// statement on it, kept together so that each transaction's invariants (counts, fences, placeholders) read in one place.
#include "rams/host/outbox.hpp"

#include <sqlite3.h>

#include <algorithm>
#include <stdexcept>

namespace rams::host {

namespace {
[[noreturn]] void fail(sqlite3* db, const std::string& what) {
  throw std::runtime_error("outbox: " + what + ": " + (db ? sqlite3_errmsg(db) : "out of memory"));
}
}  // namespace

class Outbox::Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK) fail(db, std::string("prepare ") + sql);
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int index, std::int64_t value) {
    check(sqlite3_bind_int64(stmt_, index, value));
    return *this;
  }
  Statement& bind(int index, const std::string& value) {
    check(sqlite3_bind_text(stmt_, index, value.data(), static_cast<int>(value.size()), SQLITE_TRANSIENT));
    return *this;
  }
  /// True while there is a row.
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    fail(db_, "step");
  }
  std::int64_t integer(int column) const { return sqlite3_column_int64(stmt_, column); }
  double real(int column) const { return sqlite3_column_double(stmt_, column); }
  bool isNull(int column) const { return sqlite3_column_type(stmt_, column) == SQLITE_NULL; }
  Statement& bindReal(int index, double value) {
    check(sqlite3_bind_double(stmt_, index, value));
    return *this;
  }
  std::string text(int column) const {
    const auto* data = reinterpret_cast<const char*>(sqlite3_column_text(stmt_, column));
    return data ? std::string(data, static_cast<std::size_t>(sqlite3_column_bytes(stmt_, column))) : std::string();
  }

 private:
  void check(int rc) {
    if (rc != SQLITE_OK) fail(db_, "bind");
  }
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

namespace {
/// Rolls back unless committed, so an exception never leaves a transaction open.
class Transaction {
 public:
  explicit Transaction(sqlite3* db) : db_(db) {
    if (sqlite3_exec(db_, "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) != SQLITE_OK) fail(db_, "begin");
  }
  ~Transaction() {
    if (!committed_) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }
  void commit() {
    if (sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr) != SQLITE_OK) fail(db_, "commit");
    committed_ = true;
  }

 private:
  sqlite3* db_;
  bool committed_ = false;
};
}  // namespace

Outbox::Outbox(OutboxOptions options) : options_(std::move(options)) {
  if (sqlite3_open_v2(options_.path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX,
                      nullptr) != SQLITE_OK) {
    const std::string message = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    throw std::runtime_error("outbox: cannot open " + options_.path.string() + ": " + message);
  }
  sqlite3_busy_timeout(db_, 5000);
  exec("PRAGMA journal_mode=WAL");
  exec(options_.synchronous_full ? "PRAGMA synchronous=FULL" : "PRAGMA synchronous=NORMAL");
  exec("CREATE TABLE IF NOT EXISTS devices(device TEXT PRIMARY KEY, last_seq INTEGER NOT NULL,"
       " dropped_measurements INTEGER NOT NULL DEFAULT 0, dropped_batches INTEGER NOT NULL DEFAULT 0)");
  // The WAL is checkpointed every 256 pages (1 MiB) and cut back to 4 MiB, not to nothing, when it restarts: the
  // backlog's deletes then reuse WAL space already on disk, so uploading neither fills a full disk further nor
  // needs free space to make progress.
  exec("PRAGMA wal_autocheckpoint=256");
  exec("PRAGMA journal_size_limit=4194304");
  // A row with first_seq set is a run of dropped batches first_seq..seq, sent as that many empty batches: a run
  // costs one row whatever its length, so placeholders cannot outgrow max_bytes.
  exec("CREATE TABLE IF NOT EXISTS batches(id INTEGER PRIMARY KEY, device TEXT NOT NULL, seq INTEGER NOT NULL,"
       " measurements INTEGER NOT NULL, payload TEXT NOT NULL, first_seq INTEGER, UNIQUE(device, seq))");
  // Each schema question in a statement of its own, finalized before the schema changes (a table cannot be
  // dropped while a statement is open).
  const auto has_column = [this](const char* table, const char* column) {
    Statement query(db_, "SELECT count(*) FROM pragma_table_info(?) WHERE name=?");
    query.bind(1, std::string(table)).bind(2, std::string(column));
    return query.step() && query.integer(0) > 0;
  };
  if (!has_column("batches", "first_seq")) exec("ALTER TABLE batches ADD COLUMN first_seq INTEGER");
  // Finds the oldest batch that still holds data without stepping over dropped placeholders.
  exec("CREATE INDEX IF NOT EXISTS batches_with_data ON batches(id) WHERE measurements>0");
  // AUTOINCREMENT: an event id is never used twice, even after the table was empty, so the uplink (which sends
  // the events after the last id it sent) never takes a new event for one already sent.
  exec("CREATE TABLE IF NOT EXISTS events(id INTEGER PRIMARY KEY AUTOINCREMENT, device TEXT NOT NULL,"
       " payload TEXT NOT NULL, fence_seq INTEGER NOT NULL DEFAULT 0)");
  // Outboxes written before events had fences: their events leave with the device's next acknowledgement.
  if (!has_column("devices", "clock_device_us")) {
    exec("ALTER TABLE devices ADD COLUMN clock_device_us REAL");
    exec("ALTER TABLE devices ADD COLUMN clock_offset_ns REAL");
  }
  if (!has_column("events", "fence_seq")) exec("ALTER TABLE events ADD COLUMN fence_seq INTEGER NOT NULL DEFAULT 0");
  bool reuses_ids = false;
  {
    Statement table(db_, "SELECT sql FROM sqlite_master WHERE type='table' AND name='events'");
    reuses_ids = table.step() && table.text(0).find("AUTOINCREMENT") == std::string::npos;
  }
  if (reuses_ids) {
    // Outboxes written before: the same rows, ids kept, in a table that never reuses them.
    exec("BEGIN IMMEDIATE;"
         "CREATE TABLE events_new(id INTEGER PRIMARY KEY AUTOINCREMENT, device TEXT NOT NULL, payload TEXT NOT NULL,"
         " fence_seq INTEGER NOT NULL DEFAULT 0);"
         "INSERT INTO events_new(id, device, payload, fence_seq) SELECT id, device, payload, fence_seq FROM events;"
         "DROP TABLE events; ALTER TABLE events_new RENAME TO events; COMMIT");
  }
  recount();
}

Outbox::~Outbox() { sqlite3_close(db_); }

void Outbox::exec(const char* sql) {
  char* error = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &error) != SQLITE_OK) {
    const std::string message = error ? error : "unknown error";
    sqlite3_free(error);
    throw std::runtime_error(std::string("outbox: ") + sql + ": " + message);
  }
}

void Outbox::recount() {
  Statement count(db_,
                  "SELECT coalesce(sum(seq - coalesce(first_seq, seq) + 1),0), coalesce(sum(measurements),0),"
                  " coalesce(sum(length(payload)),0) FROM batches");
  count.step();
  stored_batches_ = static_cast<std::uint64_t>(count.integer(0));
  stored_measurements_ = static_cast<std::uint64_t>(count.integer(1));
  stored_bytes_ = static_cast<std::uint64_t>(count.integer(2));
  Statement events(db_, "SELECT count(*) FROM events");
  events.step();
  stored_events_ = static_cast<std::uint64_t>(events.integer(0));
}

std::uint64_t Outbox::lastSeq(const std::string& device) {
  Statement query(db_, "SELECT last_seq FROM devices WHERE device=?");
  query.bind(1, device);
  return query.step() ? static_cast<std::uint64_t>(query.integer(0)) : 0;
}

void Outbox::dropOldestUntilFits(std::uint64_t incoming) {
  while (stored_measurements_ > 0 && stored_bytes_ + incoming > options_.max_bytes) {
    Statement oldest(db_,
                     "SELECT id, device, seq, measurements, length(payload) FROM batches WHERE measurements>0"
                     " ORDER BY id LIMIT 1");
    if (!oldest.step()) break;
    const std::int64_t id = oldest.integer(0);
    const std::string device = oldest.text(1);
    const auto seq = static_cast<std::uint64_t>(oldest.integer(2));
    const auto measurements = static_cast<std::uint64_t>(oldest.integer(3));
    const auto bytes = static_cast<std::uint64_t>(oldest.integer(4));
    if (options_.empty_batch) {
      replaceByPlaceholder(id, device, seq, bytes);
    } else {
      Statement remove(db_, "DELETE FROM batches WHERE id=?");
      remove.bind(1, id).step();
      stored_batches_ -= 1;
      stored_bytes_ -= bytes;
    }
    Statement count(db_,
                    "UPDATE devices SET dropped_measurements=dropped_measurements+?, dropped_batches=dropped_batches+1"
                    " WHERE device=?");
    count.bind(1, static_cast<std::int64_t>(measurements)).bind(2, device).step();
    stored_measurements_ -= measurements;
    dropped_measurements_total_ += measurements;
  }
}

void Outbox::replaceByPlaceholder(std::int64_t id, const std::string& device, std::uint64_t seq,
                                  std::uint64_t bytes) {
  // Joined to the run of placeholders just before it and the one just after it (an event's fence), if any.
  std::vector<std::int64_t> parts{id};
  std::uint64_t first = seq, last = seq;
  std::uint64_t removed_bytes = bytes;
  if (seq > 1) {
    Statement before(db_,
                     "SELECT id, coalesce(first_seq, seq), length(payload) FROM batches"
                     " WHERE device=? AND seq=? AND measurements=0");
    before.bind(1, device).bind(2, static_cast<std::int64_t>(seq - 1));
    if (before.step()) {
      parts.push_back(before.integer(0));
      first = static_cast<std::uint64_t>(before.integer(1));
      removed_bytes += static_cast<std::uint64_t>(before.integer(2));
    }
  }
  {
    Statement after(db_,
                    "SELECT id, seq, length(payload) FROM batches"
                    " WHERE device=? AND coalesce(first_seq, seq)=? AND measurements=0");
    after.bind(1, device).bind(2, static_cast<std::int64_t>(seq + 1));
    if (after.step()) {
      parts.push_back(after.integer(0));
      last = static_cast<std::uint64_t>(after.integer(1));
      removed_bytes += static_cast<std::uint64_t>(after.integer(2));
    }
  }
  for (const std::int64_t part : parts) {
    Statement remove(db_, "DELETE FROM batches WHERE id=?");
    remove.bind(1, part).step();
  }
  // The run keeps the oldest id of its parts, so it stays where they were in the drop order.
  const std::string placeholder = options_.empty_batch(device, last);
  Statement insert(db_,
                   "INSERT INTO batches(id, device, seq, measurements, payload, first_seq) VALUES(?, ?, ?, 0, ?, ?)");
  insert.bind(1, *std::min_element(parts.begin(), parts.end())).bind(2, device);
  insert.bind(3, static_cast<std::int64_t>(last)).bind(4, placeholder).bind(5, static_cast<std::int64_t>(first)).step();
  stored_bytes_ = stored_bytes_ - removed_bytes + placeholder.size();
}

std::optional<DeviceClock> Outbox::storedClock(const std::string& device) {
  Statement query(db_, "SELECT clock_device_us, clock_offset_ns FROM devices WHERE device=? AND clock_device_us IS NOT NULL");
  query.bind(1, device);
  if (!query.step()) return std::nullopt;
  return DeviceClock{query.real(0), query.real(1)};
}

std::uint64_t Outbox::append(const std::string& device, std::uint32_t measurements,
                             const std::function<std::string(std::uint64_t)>& makePayload, const DeviceClock* clock) {
  const auto before = std::tuple(stored_batches_, stored_measurements_, stored_bytes_, dropped_measurements_total_);
  try {
    Transaction transaction(db_);
    const std::uint64_t seq = lastSeq(device) + 1;
    const std::string payload = makePayload(seq);
    dropOldestUntilFits(payload.size());
    Statement upsert(db_,
                     "INSERT INTO devices(device, last_seq) VALUES(?, ?)"
                     " ON CONFLICT(device) DO UPDATE SET last_seq=excluded.last_seq");
    upsert.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).step();
    Statement insert(db_, "INSERT INTO batches(device, seq, measurements, payload) VALUES(?, ?, ?, ?)");
    insert.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).bind(3, measurements).bind(4, payload).step();
    if (clock) {
      Statement save(db_, "UPDATE devices SET clock_device_us=?, clock_offset_ns=? WHERE device=?");
      save.bindReal(1, clock->device_us).bindReal(2, clock->offset_ns).bind(3, device).step();
    }
    transaction.commit();
    stored_batches_ += 1;
    stored_measurements_ += measurements;
    stored_bytes_ += payload.size();
    return seq;
  } catch (...) {
    std::tie(stored_batches_, stored_measurements_, stored_bytes_, dropped_measurements_total_) = before;
    throw;
  }
}

std::vector<OutboxBatch> Outbox::batchesAfter(const std::string& device, std::uint64_t afterSeq, std::size_t limit) {
  Statement query(db_,
                  "SELECT seq, measurements, payload, coalesce(first_seq, seq) FROM batches WHERE device=? AND seq>?"
                  " ORDER BY seq LIMIT ?");
  query.bind(1, device).bind(2, static_cast<std::int64_t>(afterSeq)).bind(3, static_cast<std::int64_t>(limit));
  std::vector<OutboxBatch> batches;
  while (batches.size() < limit && query.step()) {
    const auto seq = static_cast<std::uint64_t>(query.integer(0));
    const auto first = std::max(static_cast<std::uint64_t>(query.integer(3)), afterSeq + 1);
    if (first < seq && options_.empty_batch) {  // a run of placeholders: one empty batch per seq
      for (std::uint64_t s = first; s <= seq && batches.size() < limit; ++s) {
        batches.push_back(OutboxBatch{device, s, 0, options_.empty_batch(device, s)});
      }
      continue;
    }
    batches.push_back(OutboxBatch{device, seq, static_cast<std::uint32_t>(query.integer(1)), query.text(2)});
  }
  return batches;
}

std::vector<std::string> Outbox::devicesWithBacklog() {
  Statement query(db_,
                  "SELECT device FROM devices d WHERE EXISTS(SELECT 1 FROM batches b WHERE b.device=d.device)"
                  " ORDER BY device");
  std::vector<std::string> devices;
  while (query.step()) devices.push_back(query.text(0));
  return devices;
}

std::uint64_t Outbox::acknowledge(const std::string& device, std::uint64_t seq) {
  Transaction transaction(db_);
  Statement sum(db_,
                "SELECT coalesce(sum(seq - coalesce(first_seq, seq) + 1),0), coalesce(sum(measurements),0),"
                " coalesce(sum(length(payload)),0) FROM batches WHERE device=? AND seq<=?");
  sum.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).step();
  auto batches = static_cast<std::uint64_t>(sum.integer(0));
  const auto measurements = static_cast<std::uint64_t>(sum.integer(1));
  const auto bytes = static_cast<std::uint64_t>(sum.integer(2));
  Statement remove(db_, "DELETE FROM batches WHERE device=? AND seq<=?");
  remove.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).step();
  // A run of placeholders that the ack reaches into loses its acknowledged part.
  Statement straddling(db_, "SELECT first_seq FROM batches WHERE device=? AND first_seq<=? AND seq>?");
  straddling.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).bind(3, static_cast<std::int64_t>(seq));
  if (straddling.step()) {
    batches += seq - static_cast<std::uint64_t>(straddling.integer(0)) + 1;
    Statement trim(db_, "UPDATE batches SET first_seq=? WHERE device=? AND first_seq<=? AND seq>?");
    trim.bind(1, static_cast<std::int64_t>(seq + 1)).bind(2, device).bind(3, static_cast<std::int64_t>(seq));
    trim.bind(4, static_cast<std::int64_t>(seq)).step();
  }
  Statement fenced(db_, "DELETE FROM events WHERE device=? AND fence_seq<=?");
  fenced.bind(1, device).bind(2, static_cast<std::int64_t>(seq)).step();
  const auto events = static_cast<std::uint64_t>(sqlite3_changes(db_));
  transaction.commit();
  stored_events_ -= events;
  stored_batches_ -= batches;
  stored_measurements_ -= measurements;
  stored_bytes_ -= bytes;
  return measurements;
}

std::uint64_t Outbox::insertEvent(const std::string& device, const std::string& payload) {
  const std::uint64_t fence = lastSeq(device) + 1;
  if (options_.empty_batch) {
    const std::string placeholder = options_.empty_batch(device, fence);
    Statement upsert(db_,
                     "INSERT INTO devices(device, last_seq) VALUES(?, ?)"
                     " ON CONFLICT(device) DO UPDATE SET last_seq=excluded.last_seq");
    upsert.bind(1, device).bind(2, static_cast<std::int64_t>(fence)).step();
    Statement insert(db_, "INSERT INTO batches(device, seq, measurements, payload) VALUES(?, ?, 0, ?)");
    insert.bind(1, device).bind(2, static_cast<std::int64_t>(fence)).bind(3, placeholder).step();
    stored_batches_ += 1;
    stored_bytes_ += placeholder.size();
  }
  Statement insert(db_, "INSERT INTO events(device, payload, fence_seq) VALUES(?, ?, ?)");
  insert.bind(1, device).bind(2, payload).bind(3, static_cast<std::int64_t>(fence)).step();
  stored_events_ += 1;
  return fence;
}

std::optional<std::uint64_t> Outbox::oldestSeq(const std::string& device) {
  Statement query(db_, "SELECT min(coalesce(first_seq, seq)) FROM batches WHERE device=?");
  query.bind(1, device);
  if (!query.step() || query.isNull(0)) return std::nullopt;
  return static_cast<std::uint64_t>(query.integer(0));
}

void Outbox::storeLostAsEmpty(const std::string& device, std::uint64_t first, std::uint64_t last,
                              const std::string& event_payload) {
  if (!options_.empty_batch) throw std::logic_error("outbox: lost batches need empty_batch in the options");
  if (first == 0 || last < first) throw std::invalid_argument("outbox: empty seq range for lost batches");
  if (const auto oldest = oldestSeq(device); oldest && *oldest <= last)
    throw std::invalid_argument("outbox: lost batches overlap stored seq " + std::to_string(*oldest));
  if (last > lastSeq(device)) throw std::invalid_argument("outbox: lost batches past the last seq assigned");
  const auto before = std::tuple(stored_batches_, stored_bytes_, stored_events_);
  try {
    Transaction transaction(db_);
    const std::string placeholder = options_.empty_batch(device, last);
    Statement insert(db_, "INSERT INTO batches(device, seq, measurements, payload, first_seq) VALUES(?, ?, 0, ?, ?)");
    insert.bind(1, device).bind(2, static_cast<std::int64_t>(last)).bind(3, placeholder);
    insert.bind(4, static_cast<std::int64_t>(first)).step();
    stored_batches_ += last - first + 1;
    stored_bytes_ += placeholder.size();
    insertEvent(device, event_payload);
    transaction.commit();
  } catch (...) {
    std::tie(stored_batches_, stored_bytes_, stored_events_) = before;
    throw;
  }
}

std::uint64_t Outbox::appendEvent(const std::string& device, const std::string& payload) {
  const auto before = std::tuple(stored_batches_, stored_bytes_, stored_events_);
  try {
    Transaction transaction(db_);
    const std::uint64_t fence = insertEvent(device, payload);
    transaction.commit();
    return fence;
  } catch (...) {
    std::tie(stored_batches_, stored_bytes_, stored_events_) = before;
    throw;
  }
}

std::vector<OutboxEvent> Outbox::eventsAfter(std::int64_t afterId, std::size_t limit) {
  Statement query(db_, "SELECT id, device, fence_seq, payload FROM events WHERE id>? ORDER BY id LIMIT ?");
  query.bind(1, afterId).bind(2, static_cast<std::int64_t>(limit));
  std::vector<OutboxEvent> events;
  while (query.step()) {
    events.push_back(OutboxEvent{query.integer(0), query.text(1), static_cast<std::uint64_t>(query.integer(2)),
                                 query.text(3)});
  }
  return events;
}

void Outbox::saveLost() {
  for (const auto& [device, lost] : unsaved_lost_) {
    Statement upsert(db_,
                     "INSERT INTO devices(device, last_seq, dropped_measurements, dropped_batches) VALUES(?, 0, ?, ?)"
                     " ON CONFLICT(device) DO UPDATE SET"
                     " dropped_measurements=dropped_measurements+excluded.dropped_measurements,"
                     " dropped_batches=dropped_batches+excluded.dropped_batches");
    upsert.bind(1, device).bind(2, static_cast<std::int64_t>(lost.measurements));
    upsert.bind(3, static_cast<std::int64_t>(lost.batches)).step();
  }
}

void Outbox::countLost(const std::string& device, std::uint64_t measurements) {
  dropped_measurements_total_ += measurements;
  auto& lost = unsaved_lost_[device];
  lost.measurements += measurements;
  lost.batches += 1;
  try {
    Transaction transaction(db_);
    saveLost();
    transaction.commit();
    unsaved_lost_.clear();
  } catch (const std::exception&) {
    // Kept in memory and written with the next count or drop report that can be.
  }
}

std::vector<UnreportedDrop> Outbox::unreportedDrops() {
  Statement query(db_,
                  "SELECT device, dropped_measurements, dropped_batches FROM devices WHERE dropped_batches>0"
                  " ORDER BY device");
  std::vector<UnreportedDrop> drops;
  while (query.step()) {
    drops.push_back(UnreportedDrop{query.text(0), static_cast<std::uint64_t>(query.integer(1)),
                                   static_cast<std::uint64_t>(query.integer(2))});
  }
  return drops;
}

std::vector<UnreportedDrop> Outbox::reportDrops(const std::function<std::string(const UnreportedDrop&)>& makePayload) {
  const auto before = std::tuple(stored_batches_, stored_bytes_, stored_events_);
  try {
    Transaction transaction(db_);
    saveLost();
    const auto drops = unreportedDrops();
    for (const auto& drop : drops) {
      insertEvent(drop.device, makePayload(drop));
      Statement clear(db_, "UPDATE devices SET dropped_measurements=0, dropped_batches=0 WHERE device=?");
      clear.bind(1, drop.device).step();
    }
    transaction.commit();
    unsaved_lost_.clear();
    return drops;
  } catch (...) {
    std::tie(stored_batches_, stored_bytes_, stored_events_) = before;
    throw;
  }
}

void Outbox::checkpoint() { exec("PRAGMA wal_checkpoint(TRUNCATE)"); }

}  // namespace rams::host
