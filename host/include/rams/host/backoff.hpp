#pragma once
// Exponential backoff with full jitter: the n-th retry waits uniformly in [min, min(max, min * 2^n)].
#include <algorithm>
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

}  // namespace rams::host
