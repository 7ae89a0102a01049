#pragma once
// Durable store-and-forward outbox (SQLite, WAL). Every measurement batch is committed here before it is sent;
// rows leave only when the server acknowledges them cumulatively. Batch sequence numbers are per device,
// start at 1, never reused (the next number is persisted with each append, so it survives restarts and acks).
// Events (faults, resets, drop reports) have no acknowledgement of their own on the wire: each is stored with a
// fence, an empty batch of its device appended in the same transaction, and leaves when that batch is
// acknowledged. The uplink sends an event before its fence on the same connection and the server handles a
// connection's messages in order, so an acknowledged fence means the event arrived (at least once: an event
// sent on a connection that broke before the fence was acknowledged is sent again).
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

struct sqlite3;
struct sqlite3_stmt;

namespace rams::host {

struct OutboxOptions {
  std::filesystem::path path;                    ///< database file; created if missing
  std::uint64_t max_bytes = 1ull << 30;          ///< limit on stored batch payload bytes (default 1 GiB); oldest dropped
  bool synchronous_full = true;                  ///< fsync every commit (survives power loss); false = NORMAL (survives kill -9)
  /// Payload of an empty batch with the given device and seq. When set, a dropped batch is replaced by this
  /// placeholder instead of deleted, so the server (which acks the highest seq up to which it has every
  /// batch) never waits for a seq that will not come. When empty, dropped batches are deleted.
  std::function<std::string(const std::string& device, std::uint64_t seq)> empty_batch;
};

struct OutboxBatch {
  std::string device;            ///< device serial
  std::uint64_t seq = 0;         ///< per-device batch sequence number (1, 2, ...)
  std::uint32_t measurements = 0;///< number of measurements in the batch
  std::string payload;           ///< the message exactly as it goes on the wire
};

struct OutboxEvent {
  std::int64_t id = 0;         ///< increasing in order of appending
  std::string device;          ///< device serial
  std::uint64_t fence_seq = 0; ///< the event leaves when the device's batches up to this seq are acknowledged
  std::string payload;         ///< the message exactly as it goes on the wire
};

/// How the device time of the last measurement committed was mapped to UTC: a restarted gateway continues from
/// it, so its first samples join the previous run's without a step (TimeMapper::continueFrom).
struct DeviceClock {
  double device_us = 0;  ///< device time of that measurement, µs
  double offset_ns = 0;  ///< UTC ns - device µs * 1000 applied to it
};

/// Measurements dropped because the outbox was full and not yet reported to the server.
struct UnreportedDrop {
  std::string device;
  std::uint64_t measurements = 0;
  std::uint64_t batches = 0;
};

class Outbox {
 public:
  explicit Outbox(OutboxOptions options);
  ~Outbox();
  Outbox(const Outbox&) = delete;
  Outbox& operator=(const Outbox&) = delete;

  /// Assigns the device's next sequence number, builds the payload for it and commits both in one transaction.
  /// Drops the oldest batches (any device) first if the limit would be exceeded; the drop is counted atomically.
  /// Returns the sequence number assigned.
  /// `clock`, when given, is the time mapping of the batch's last measurement, stored in the same transaction
  /// (see DeviceClock).
  std::uint64_t append(const std::string& device, std::uint32_t measurements,
                       const std::function<std::string(std::uint64_t seq)>& makePayload,
                       const DeviceClock* clock = nullptr);
  /// The time mapping stored with the device's last append, if any.
  std::optional<DeviceClock> storedClock(const std::string& device);

  /// Up to `limit` batches of `device` with seq > afterSeq, in seq order.
  std::vector<OutboxBatch> batchesAfter(const std::string& device, std::uint64_t afterSeq, std::size_t limit);
  /// Devices that have at least one stored batch.
  std::vector<std::string> devicesWithBacklog();
  /// Cumulative acknowledgement: deletes the device's batches with seq <= seq and the events they fence.
  /// Returns measurements deleted.
  std::uint64_t acknowledge(const std::string& device, std::uint64_t seq);

  /// Stores an event and its fence batch in one transaction; returns the fence seq. Without `empty_batch` in
  /// the options the fence is the device's next real batch.
  std::uint64_t appendEvent(const std::string& device, const std::string& payload);
  /// Up to `limit` stored events with id > afterId, in id order.
  std::vector<OutboxEvent> eventsAfter(std::int64_t afterId, std::size_t limit);

  /// The device's oldest stored seq, placeholders included; none when nothing of it is stored.
  std::optional<std::uint64_t> oldestSeq(const std::string& device);
  /// Seqs first..last were acknowledged and deleted, and the server now says it does not hold them (its database
  /// lost them): stores them as a run of placeholders (sent as that many empty batches, so the server's seqs stay
  /// contiguous) together with the event that reports it, in one transaction. Needs `empty_batch` in the options.
  void storeLostAsEmpty(const std::string& device, std::uint64_t first, std::uint64_t last,
                        const std::string& event_payload);

  /// Counts measurements that never got into the outbox (its disk full, or below the reserve) with the drops of a
  /// full outbox: the same counters, reported the same way. When even the counter cannot be written, the count
  /// waits in memory and is written with the next one that can.
  void countLost(const std::string& device, std::uint64_t measurements);

  /// Drops not yet reported (counted in the same transaction as each drop, so they survive a crash).
  std::vector<UnreportedDrop> unreportedDrops();
  /// Turns every unreported drop into a durable event (payload from `makePayload`) and clears the counters,
  /// in one transaction. Returns what was turned into events.
  std::vector<UnreportedDrop> reportDrops(const std::function<std::string(const UnreportedDrop&)>& makePayload);

  std::uint64_t storedBatches() const { return stored_batches_; }  ///< batches not yet acknowledged, placeholders included
  std::uint64_t storedMeasurements() const { return stored_measurements_; }
  std::uint64_t storedBytes() const { return stored_bytes_; }
  std::uint64_t storedEvents() const { return stored_events_; }
  std::uint64_t droppedMeasurementsTotal() const { return dropped_measurements_total_; }
  /// Last sequence number assigned to the device (0 if none).
  std::uint64_t lastSeq(const std::string& device);

  /// Moves the WAL into the database file (clean shutdown).
  void checkpoint();

 private:
  class Statement;
  void exec(const char* sql);
  void dropOldestUntilFits(std::uint64_t incoming);
  // Turns a dropped batch into a placeholder, joined with the placeholders next to it into one run.
  void replaceByPlaceholder(std::int64_t id, const std::string& device, std::uint64_t seq, std::uint64_t bytes);
  std::uint64_t insertEvent(const std::string& device, const std::string& payload);  // inside a transaction
  void recount();
  void saveLost();  // writes unsaved_lost_ into the drop counters, inside a transaction

  sqlite3* db_ = nullptr;
  OutboxOptions options_;
  std::uint64_t stored_batches_ = 0;
  std::uint64_t stored_measurements_ = 0;
  std::uint64_t stored_bytes_ = 0;
  std::uint64_t stored_events_ = 0;
  std::uint64_t dropped_measurements_total_ = 0;
  struct Lost {
    std::uint64_t measurements = 0;
    std::uint64_t batches = 0;
  };
  std::map<std::string, Lost> unsaved_lost_;  // countLost() counts not yet written (the disk refused them too)
};

}  // namespace rams::host
