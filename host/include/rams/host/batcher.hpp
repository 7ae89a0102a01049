#pragma once
// Measurements on their way from a device into the outbox. Each device's wait in a MeasurementBuffer until its
// clock mapping settles (TimeMapper::settled, at most kMaxTimeHold); then the Batcher stamps them with UTC and
// appends them to the outbox in batches of at most max_batch_measurements. It also keeps the outbox's disk
// reserve: below it, and while appends fail (disk full, I/O error), the samples are dropped and counted like
// those of a full outbox, and the failure is logged when it starts, every 10 s while it lasts and when it ends.
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "rams/host/gateway_config.hpp"
#include "rams/host/outbox.hpp"
#include "rams/host/time_mapper.hpp"
#include "rams/proto/device_messages.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host {

/// Measurements are committed to the outbox at least this often (and whenever a batch is full).
inline constexpr std::chrono::milliseconds kBatchInterval{20};
/// Measurements wait at most this long for the time estimate to settle (TimeMapper::settled) before they are
/// mapped and committed anyway: a burst of frames that waited in the serial link is read within milliseconds.
inline constexpr std::chrono::milliseconds kMaxTimeHold{100};
/// Measurements held while a device's serial number is unknown (before its hello), at most.
inline constexpr std::size_t kMaxSamplesBeforeHello = 4096;

/// One device's measurements not yet in the outbox; t_ns is set from device_us when they are flushed.
struct MeasurementBuffer {
  proto::json::MeasurementColumns pending;
  std::vector<std::uint64_t> device_us;  ///< device time of each pending measurement, µs
  std::chrono::steady_clock::time_point oldest{};
  std::uint64_t dropped_before_hello = 0;  ///< not held for want of room before the hello

  std::size_t size() const { return pending.size(); }
  /// Adds a measurement frame's samples (device time base_us + offset). Before the hello (named false) at most
  /// kMaxSamplesBeforeHello are held, the rest counted in dropped_before_hello. Returns the samples added.
  std::size_t add(std::uint64_t base_us, const proto::Measurement& measurement, bool named);
  void clear();
};

class Batcher {
 public:
  Batcher(Outbox& outbox, const GatewayConfig& config) : outbox_(outbox), config_(config) {}

  /// Maps the buffer's device times to UTC with `time` and appends them to the outbox as `serial`'s batches,
  /// then empties the buffer. Without force it waits (does nothing) while the estimate has not settled and the
  /// oldest measurement is younger than kMaxTimeHold. True when measurements were taken from the buffer.
  bool flush(const std::string& serial, MeasurementBuffer& buffer, TimeMapper& time, bool force);

  bool diskLow() const { return disk_low_; }             ///< free space below outbox_reserve_bytes
  bool appendFailing() const { return !append_failure_.empty(); }
  const std::string& appendError() const { return append_failure_; }  ///< empty while appends work

 private:
  bool belowReserve();  // statvfs of the outbox's directory, at most every 500 ms
  void appendFailed(const std::string& serial, std::size_t count, const std::string& reason);
  void appendWorked();

  Outbox& outbox_;
  const GatewayConfig& config_;
  bool disk_low_ = false;
  std::string append_failure_;
  std::uint64_t lost_while_failing_ = 0;
  std::chrono::steady_clock::time_point last_loss_summary_{};
  std::chrono::steady_clock::time_point free_checked_{};
  bool below_reserve_ = false;
};

}  // namespace rams::host
