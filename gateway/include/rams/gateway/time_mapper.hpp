#pragma once
// Maps a device's microsecond clock to UTC nanoseconds. Each received frame gives one observation
// (device time, host UTC at reception); reception lags the true time by a positive, jittery latency, so the
// offset follows the lower envelope of (host - device): per window the minimum, and a least-squares line through
// the recent window minima gives offset and drift. A device clock that runs backwards, or a hello, is a reset:
// the estimate restarts and the caller is told so it can report a device_reset event.
#include <cstddef>
#include <cstdint>
#include <deque>

namespace rams::gateway {

struct TimeMapperOptions {
  std::int64_t window_us = 2'000'000;          ///< device time per lower-envelope window, µs (default 2 s)
  std::size_t windows = 30;                    ///< window minima kept for the drift fit (default 30, i.e. 60 s)
  std::int64_t backwards_tolerance_us = 1000;  ///< device time may step back this much before it counts as a reset, µs
  double max_drift = 500e-6;                   ///< largest plausible clock rate error, dimensionless (default 500 ppm)
  /// Device time the window minima must span before a drift is fitted, µs (default 20 s). Over a shorter span
  /// the latency jitter of a loaded host (a millisecond over 2 s is 500 ppm) would pass for drift; until then
  /// the drift is taken as 0 and only the offset is followed.
  std::int64_t min_fit_span_us = 20'000'000;
};

class TimeMapper {
 public:
  explicit TimeMapper(TimeMapperOptions options = {}) : options_(options) {}

  /// Adds an observation; returns true if it revealed a device reset (time went backwards).
  bool observe(std::uint64_t device_us, std::int64_t host_utc_ns);
  /// Forgets everything (hello received: the device may have restarted).
  void reset();

  /// UTC ns for a device time; strictly increasing over successive calls between resets.
  /// Before the first observation this returns 0.
  std::int64_t toUtcNs(std::uint64_t device_us);

  bool synchronised() const { return have_observation_; }
  double drift() const { return drift_; }  ///< estimated (device clock rate - host clock rate) ratio, dimensionless
  std::uint64_t resets() const { return resets_; }

 private:
  struct WindowMinimum {
    double device_us;
    double offset_ns;  // host_ns - device_us * 1000
  };
  void refit();

  TimeMapperOptions options_;
  bool have_observation_ = false;
  std::uint64_t last_device_us_ = 0;
  std::int64_t window_start_us_ = 0;
  WindowMinimum current_{};
  std::deque<WindowMinimum> minima_;
  double anchor_device_us_ = 0;  // fit line: offset(d) = anchor_offset_ns_ + slope * (d - anchor_device_us_)
  double anchor_offset_ns_ = 0;
  double slope_ns_per_us_ = 0;
  double drift_ = 0;
  std::int64_t last_output_ns_ = 0;
  std::uint64_t resets_ = 0;
};

}  // namespace rams::gateway
