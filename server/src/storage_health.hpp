// Whether the server can store what gateways send: batch writes that fail (disk full, I/O error) and the free
// space of the data directory's file system against the reserve. Read by ingest (refuse early), /healthz and
// /metrics; each change of state is logged once, not once per batch.
#pragma once
#include <sys/statvfs.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <limits>
#include <mutex>
#include <optional>
#include <string>

namespace rams::server {

class StorageHealth {
 public:
  explicit StorageHealth(std::string data_dir) : data_dir_(std::move(data_dir)) {}

  // A failing period, from its first failed batch write to the next committed one.
  struct Period {
    int64_t since_ns = 0;
    int64_t until_ns = 0;
    uint64_t failed_batches = 0;
    std::string first_reason;
  };

  // Returns true when this failure starts a failing period.
  bool failed(const std::string& reason, int64_t now_ns) {
    ++failures_;
    std::lock_guard lock(mutex_);
    ++period_.failed_batches;
    if (failing_) return false;
    failing_ = true;
    period_.since_ns = now_ns;
    period_.first_reason = reason;
    return true;
  }
  // A batch was committed: the failing period that this ends, if one was running.
  std::optional<Period> committed(int64_t now_ns) {
    if (!failing_.load()) return std::nullopt;
    std::lock_guard lock(mutex_);
    if (!failing_) return std::nullopt;
    failing_ = false;
    Period ended = period_;
    ended.until_ns = now_ns;
    period_ = Period{};
    return ended;
  }
  bool failing() const { return failing_.load(); }
  std::string reason() const {
    std::lock_guard lock(mutex_);
    return failing_ ? period_.first_reason : std::string();
  }
  uint64_t failures() const { return failures_.load(); }

  // Free bytes for an unprivileged writer on the data directory's file system, measured at most every 500 ms
  // (ingest asks for every batch). UINT64_MAX if the file system cannot be asked.
  uint64_t freeBytes() {
    const int64_t now = std::chrono::steady_clock::now().time_since_epoch().count();
    if (now - measured_at_.load() >= kFreshNs) {
      measured_at_ = now;
      struct statvfs fs {};
      free_ = statvfs(data_dir_.c_str(), &fs) == 0 ? static_cast<uint64_t>(fs.f_bavail) * fs.f_frsize : UINT64_MAX;
    }
    return free_.load();
  }
  // Tracks whether free space is below the reserve; true when that changed (log it once).
  bool setBelowReserve(bool below) { return below_reserve_.exchange(below) != below; }
  bool belowReserve() const { return below_reserve_.load(); }

 private:
  static constexpr int64_t kFreshNs = 500'000'000;
  const std::string data_dir_;
  mutable std::mutex mutex_;
  std::atomic<bool> failing_{false};
  Period period_;
  std::atomic<uint64_t> failures_{0};
  std::atomic<int64_t> measured_at_{std::numeric_limits<int64_t>::min() / 2};
  std::atomic<uint64_t> free_{UINT64_MAX};
  std::atomic<bool> below_reserve_{false};
};

}  // namespace rams::server
