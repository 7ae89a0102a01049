#pragma once
// Exponential backoff with full jitter: the n-th retry waits uniformly in [min, min(max, min * 2^n)]; and the
// schedule over a list of servers that applies it once per round.
#include <algorithm>
#include <cstddef>
#include <chrono>
#include <cstdint>
#include <random>

namespace rams::host {

class Backoff {
 public:
  Backoff(std::chrono::milliseconds minimum, std::chrono::milliseconds maximum)
      : minimum_(minimum), maximum_(std::max(minimum, maximum)), random_(std::random_device{}()) {}

  std::chrono::milliseconds next() {
    const auto ceiling = std::min<std::int64_t>(maximum_.count(), minimum_.count() << std::min(attempt_, 20));
    ++attempt_;
    std::uniform_int_distribution<std::int64_t> pick(minimum_.count(), std::max(minimum_.count(), ceiling));
    return std::chrono::milliseconds(pick(random_));
  }
  void succeeded() { attempt_ = 0; }
  int attempts() const { return attempt_; }

 private:
  std::chrono::milliseconds minimum_;
  std::chrono::milliseconds maximum_;
  int attempt_ = 0;
  std::mt19937_64 random_;
};

/// When to try which server of a list of `servers` after a session ended: the next one, wrapping; at once while a
/// round (one try of every server) is not over, after the backoff once it is. The round starts again after a
/// healthy session (welcomed and up for at least the backoff's minimum, so that servers that welcome and then
/// drop the gateway at once are still tried at most once per round and backoff).
class FailoverSchedule {
 public:
  FailoverSchedule(std::size_t servers, Backoff& backoff) : servers_(servers), backoff_(backoff) {}
  struct Step {
    std::size_t next;                 ///< index of the server to try now
    std::chrono::milliseconds delay;  ///< wait this long first (zero: at once)
    bool round_over;                  ///< every server failed since the last healthy session
  };
  /// The session with the current server ended; `healthy`: it was welcomed and lasted long enough.
  Step sessionEnded(bool healthy) {
    if (healthy) failed_in_round_ = 0;
    ++failed_in_round_;
    const bool round_over = failed_in_round_ >= servers_;
    if (round_over) failed_in_round_ = 0;
    if (servers_ > 1) {
      current_ = (current_ + 1) % servers_;
      ++failovers_;
    }
    return Step{current_, round_over ? backoff_.next() : std::chrono::milliseconds(0), round_over};
  }
  std::size_t current() const { return current_; }
  std::uint64_t failovers() const { return failovers_; }

 private:
  std::size_t servers_;
  Backoff& backoff_;
  std::size_t current_ = 0;
  std::size_t failed_in_round_ = 0;
  std::uint64_t failovers_ = 0;
};

}  // namespace rams::host
