#pragma once
// Maps a device's microsecond clock to UTC nanoseconds. Each received frame gives one observation
// (device time, host UTC at reception); reception lags the true time by a positive, jittery latency, so the
// offset follows the lower envelope of (host - device): per window the minimum, and a least-squares line through
// the recent window minima gives offset and drift. A device clock that runs backwards, or a hello, is a reset:
// the estimate restarts and the caller is told so it can report a device_reset event.
#include <cstddef>
#include <cstdint>
#include <deque>

namespace rams::host {

struct TimeMapperOptions {
  std::int64_t window_us = 2'000'000;          ///< device time per lower-envelope window, µs (default 2 s)
  std::size_t windows = 30;                    ///< window minima kept for the drift fit (default 30, i.e. 60 s)
  std::int64_t backwards_tolerance_us = 1000;  ///< device time may step back this much before it counts as a reset, µs
  double max_drift = 500e-6;                   ///< largest plausible clock rate error, dimensionless (default 500 ppm)
  /// Device time the window minima must span before a drift is fitted, µs (default 20 s). Over a shorter span
  /// the latency jitter of a loaded host (a millisecond over 2 s is 500 ppm) would pass for drift; until then
  /// the drift is taken as 0 and only the offset is followed.
  std::int64_t min_fit_span_us = 20'000'000;
  /// An observation that lowers the offset line by more than this, ns, shows frames arriving faster than the
  /// device made them: a burst of frames that waited in the serial link while nobody read it (a gateway
  /// restart, a replug), whose first ones overstate the offset. The estimate counts as settled only when the
  /// latest observation did not (default 1 ms); the caller holds device times until then, briefly, so a burst
  /// is mapped with the line its newest frames give and keeps the device's own spacing.
  std::int64_t settled_drop_ns = 1'000'000;
  /// A window minimum this far above the line, ns, was observed late (a backlog read at once), not at the
  /// latency floor, and is left out of the drift fit (default 50 ms, far above latency jitter).
  std::int64_t burst_drop_ns = 50'000'000;
  /// The offset applied to the output follows the line at most this fast, dimensionless (default 0.05: 0.5 ms
  /// per 10 ms of device time), so a line lowered by a few ms of latency jitter does not make two successive
  /// samples closer than the device made them; a change of more than burst_drop_ns is taken at once.
  double max_slew = 0.05;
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

  /// The offset applied to device_us by a previous run of the gateway (DeviceClock): the next samples start from
  /// it and move to this run's line at max_slew, so a restart leaves no step between the runs' samples. A line
  /// more than burst_drop_ns away (the device restarted meanwhile) is taken at once as usual.
  void continueFrom(double device_us, double offset_ns) {
    have_applied_ = true;
    applied_offset_ns_ = offset_ns;
    last_mapped_us_ = device_us;
    continued_ = true;
  }
  bool continued() const { return continued_; }  ///< continueFrom() was used since the last reset
  double appliedOffsetNs() const { return applied_offset_ns_; }  ///< offset of the last sample mapped

  /// True if this device time would count as a reset in observe() (then map what came before it first).
  bool wouldReset(std::uint64_t device_us) const {
    return have_observation_ && device_us + static_cast<std::uint64_t>(options_.backwards_tolerance_us) < last_device_us_;
  }
  /// At least two observations since the last reset, and the latest did not lower the line by more than
  /// settled_drop_ns (see TimeMapperOptions).
  bool settled() const { return observations_ >= 2 && last_drop_ns_ <= static_cast<double>(options_.settled_drop_ns); }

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
  std::uint64_t observations_ = 0;  // since the last reset
  double last_drop_ns_ = 0;         // how far the latest observation lowered the line, ns
  std::int64_t window_start_us_ = 0;
  WindowMinimum current_{};
  std::deque<WindowMinimum> minima_;
  double anchor_device_us_ = 0;  // fit line: offset(d) = anchor_offset_ns_ + slope * (d - anchor_device_us_)
  double anchor_offset_ns_ = 0;
  double slope_ns_per_us_ = 0;
  double drift_ = 0;
  std::int64_t last_output_ns_ = 0;
  bool have_applied_ = false;     // applied_offset_ valid (a sample was mapped since the last reset)
  double applied_offset_ns_ = 0;  // offset used for the last sample mapped: follows the line at max_slew
  double last_mapped_us_ = 0;
  bool continued_ = false;
  std::uint64_t resets_ = 0;
};

}  // namespace rams::host
