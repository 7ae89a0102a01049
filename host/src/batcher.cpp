#include "rams/host/batcher.hpp"

#include <sys/statvfs.h>

#include <filesystem>

#include "rams/host/log.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host {

namespace json = proto::json;

namespace {
constexpr const char* kLog = "gateway";
constexpr auto kLossSummaryInterval = std::chrono::seconds(10);
}  // namespace

std::size_t MeasurementBuffer::add(std::uint64_t base_us, const proto::Measurement& measurement, bool named) {
  if (pending.size() == 0) oldest = std::chrono::steady_clock::now();
  std::size_t added = 0;
  for (std::size_t i = 0; i < measurement.count; ++i) {
    const auto& sample = measurement.samples[i];
    if (!named && pending.size() >= kMaxSamplesBeforeHello) {
      ++dropped_before_hello;
      continue;
    }
    device_us.push_back(base_us + sample.time_offset_us);
    pending.push(0, sample.angle_rad, std::max(0.0f, sample.sigma_rad),
                 (sample.flags & proto::kMeasurementStationary) != 0, sample.bias_radps, sample.status);
    ++added;
  }
  return added;
}

void MeasurementBuffer::clear() {
  pending.clear();
  device_us.clear();
}

bool Batcher::flush(const std::string& serial, MeasurementBuffer& buffer, TimeMapper& time, bool force) {
  if (serial.empty() || buffer.size() == 0) return false;
  if (!force && !time.settled() && std::chrono::steady_clock::now() - buffer.oldest < kMaxTimeHold) return false;
  auto& pending = buffer.pending;
  for (std::size_t i = 0; i < pending.size(); ++i) pending.t_ns[i] = time.toUtcNs(buffer.device_us[i]);
  const DeviceClock clock{static_cast<double>(buffer.device_us.back()), time.appliedOffsetNs()};
  const std::size_t total = pending.size();
  for (std::size_t start = 0; start < total;) {
    const std::size_t count = std::min(config_.max_batch_measurements, total - start);
    json::MeasurementBatch batch;
    batch.device = serial;
    auto& columns = batch.samples;
    auto slice = [&](const auto& column) {
      using Column = std::decay_t<decltype(column)>;
      return Column(column.begin() + static_cast<std::ptrdiff_t>(start),
                    column.begin() + static_cast<std::ptrdiff_t>(start + count));
    };
    columns.t_ns = slice(pending.t_ns);
    columns.angle_rad = slice(pending.angle_rad);
    columns.sigma_rad = slice(pending.sigma_rad);
    columns.stationary = slice(pending.stationary);
    columns.bias_radps = slice(pending.bias_radps);
    columns.status = slice(pending.status);
    if (belowReserve()) {
      appendFailed(serial, count, "free space on the outbox's file system is below the reserve of " +
                                      std::to_string(config_.outbox_reserve_bytes) + " bytes");
      start += count;
      continue;
    }
    try {
      outbox_.append(serial, static_cast<std::uint32_t>(count), [&](std::uint64_t seq) {
        batch.seq = seq;
        std::string payload;
        json::serializeTo(payload, batch);
        return payload;
      }, start + count == total ? &clock : nullptr);
      appendWorked();
    } catch (const std::exception& error) {
      // Disk full or I/O error: the samples are lost, and counted like those of a full outbox.
      appendFailed(serial, count, error.what());
    }
    start += count;
  }
  buffer.clear();
  return true;
}

bool Batcher::belowReserve() {
  const auto now = std::chrono::steady_clock::now();
  if (config_.outbox_reserve_bytes == 0) return false;
  if (now - free_checked_ >= std::chrono::milliseconds(500)) {
    free_checked_ = now;
    auto directory = std::filesystem::path(config_.outbox_path).parent_path();
    if (directory.empty()) directory = ".";
    struct statvfs fs {};
    below_reserve_ = statvfs(directory.c_str(), &fs) == 0 &&
                     static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize < config_.outbox_reserve_bytes;
  }
  disk_low_ = below_reserve_;
  return below_reserve_;
}

void Batcher::appendFailed(const std::string& serial, std::size_t count, const std::string& reason) {
  outbox_.countLost(serial, count);
  lost_while_failing_ += count;
  const auto now = std::chrono::steady_clock::now();
  if (append_failure_.empty()) {
    append_failure_ = reason;
    last_loss_summary_ = now;
    logError(kLog, "outbox append failed (" + reason + "): new measurements are dropped and counted in "
                   "dropped_measurements, and reported to the server, until appends work again");
  } else if (now - last_loss_summary_ >= kLossSummaryInterval) {
    last_loss_summary_ = now;
    logError(kLog, "outbox appends still failing (" + reason + "): " + std::to_string(lost_while_failing_) +
                       " measurements dropped so far");
  }
}

void Batcher::appendWorked() {
  if (append_failure_.empty()) return;
  logInfo(kLog, "outbox appends work again; " + std::to_string(lost_while_failing_) +
                    " measurements were dropped while they failed (" + append_failure_ + ")");
  append_failure_.clear();
  lost_while_failing_ = 0;
}

}  // namespace rams::host
