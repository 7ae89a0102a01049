// A count the device reports as a fault at most once per interval (sample and output overruns, angle steps):
// a report when the count has changed and the interval has passed since the last report, so a burst costs one
// frame per interval and the next report carries the count reached meanwhile. No heap; device and host.
#pragma once
#include <cstdint>

namespace rams::app {

class RateLimitedFault {
 public:
  /// first_at_once: the first change is reported at once, not only once an interval since boot has passed.
  constexpr explicit RateLimitedFault(bool first_at_once, uint64_t interval_us = 1000000)
      : interval_us_(interval_us), first_at_once_(first_at_once) {}

  /// True when `count` is to be reported at device time now_us; it then counts as reported.
  bool due(uint32_t count, uint64_t now_us) {
    if (count == reported_) return false;
    const bool first = first_at_once_ && reported_ == 0;
    if (!first && now_us - last_report_us_ < interval_us_) return false;
    reported_ = count;
    last_report_us_ = now_us;
    return true;
  }

 private:
  uint64_t interval_us_;
  bool first_at_once_;
  uint32_t reported_ = 0;
  uint64_t last_report_us_ = 0;
};

}  // namespace rams::app
