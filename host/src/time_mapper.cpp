#include "rams/host/time_mapper.hpp"

#include <algorithm>
#include <cmath>

namespace rams::host {

void TimeMapper::reset() {
  have_observation_ = false;
  observations_ = 0;
  have_applied_ = false;
  last_mapped_us_ = 0;
  continued_ = false;
  minima_.clear();
  slope_ns_per_us_ = 0;
  drift_ = 0;
  // last_output_ns_ is kept: UTC output stays increasing across a device restart.
}

bool TimeMapper::observe(std::uint64_t device_us, std::int64_t host_utc_ns) {
  bool went_back = false;
  if (wouldReset(device_us)) {
    went_back = true;
    ++resets_;
    reset();
  }
  const double offset = static_cast<double>(host_utc_ns) - static_cast<double>(device_us) * 1000.0;
  if (!have_observation_) {
    have_observation_ = true;
    window_start_us_ = static_cast<std::int64_t>(device_us);
    current_ = {static_cast<double>(device_us), offset};
    anchor_device_us_ = current_.device_us;
    anchor_offset_ns_ = offset;
  } else if (static_cast<std::int64_t>(device_us) - window_start_us_ >= options_.window_us) {
    minima_.push_back(current_);
    if (minima_.size() > options_.windows) minima_.pop_front();
    window_start_us_ = static_cast<std::int64_t>(device_us);
    current_ = {static_cast<double>(device_us), offset};
    refit();
  } else if (offset < current_.offset_ns) {
    current_ = {static_cast<double>(device_us), offset};
  }
  last_device_us_ = went_back ? device_us : std::max(last_device_us_, device_us);
  // An observation below the line means the latency floor is lower than estimated: lower the line at once.
  const double predicted = anchor_offset_ns_ + slope_ns_per_us_ * (static_cast<double>(device_us) - anchor_device_us_);
  last_drop_ns_ = offset < predicted ? predicted - offset : 0.0;
  anchor_offset_ns_ -= last_drop_ns_;
  ++observations_;
  if (last_drop_ns_ > 0) {
    // Window minima far above the lowered line were observed late (a backlog read in one burst), not at the
    // latency floor: kept, they would bias the drift fit for a minute.
    std::erase_if(minima_, [&](const WindowMinimum& m) {
      const double line = anchor_offset_ns_ + slope_ns_per_us_ * (m.device_us - anchor_device_us_);
      return m.offset_ns - line > static_cast<double>(options_.burst_drop_ns);
    });
  }
  return went_back;
}

void TimeMapper::refit() {
  const double n = static_cast<double>(minima_.size());
  const double span_us = minima_.back().device_us - minima_.front().device_us;
  if (span_us < static_cast<double>(options_.min_fit_span_us)) {
    // Offset only, no slope yet: the lowest of the last few window minima (recent, so a real drift of up to
    // 100 ppm adds at most ~0.6 ms before the fit takes over).
    const auto recent = minima_.end() - static_cast<std::ptrdiff_t>(std::min<std::size_t>(3, minima_.size()));
    const auto lowest = std::min_element(recent, minima_.end(), [](const WindowMinimum& a, const WindowMinimum& b) {
      return a.offset_ns < b.offset_ns;
    });
    slope_ns_per_us_ = 0;
    drift_ = 0;
    anchor_device_us_ = lowest->device_us;
    anchor_offset_ns_ = lowest->offset_ns;
    return;
  }
  double mean_d = 0, mean_o = 0;
  for (const auto& m : minima_) {
    mean_d += m.device_us;
    mean_o += m.offset_ns;
  }
  mean_d /= n;
  mean_o /= n;
  double sdd = 0, sdo = 0;
  for (const auto& m : minima_) {
    sdd += (m.device_us - mean_d) * (m.device_us - mean_d);
    sdo += (m.device_us - mean_d) * (m.offset_ns - mean_o);
  }
  // offset slope in ns per device µs; host/device rate ratio - 1 = slope / 1000.
  const double limit = options_.max_drift * 1000.0;
  slope_ns_per_us_ = sdd > 0 ? std::clamp(sdo / sdd, -limit, limit) : 0.0;
  drift_ = -slope_ns_per_us_ / 1000.0;
  anchor_device_us_ = mean_d;
  anchor_offset_ns_ = mean_o;
  // Keep the line on the lower envelope: no window minimum lies below it.
  double lowest = 0;
  for (const auto& m : minima_) {
    lowest = std::min(lowest, m.offset_ns - (anchor_offset_ns_ + slope_ns_per_us_ * (m.device_us - anchor_device_us_)));
  }
  anchor_offset_ns_ += lowest;
}

std::int64_t TimeMapper::toUtcNs(std::uint64_t device_us) {
  if (!have_observation_) return 0;
  const double d = static_cast<double>(device_us);
  const double line = anchor_offset_ns_ + slope_ns_per_us_ * (d - anchor_device_us_);
  if (!have_applied_ || std::abs(line - applied_offset_ns_) > static_cast<double>(options_.burst_drop_ns)) {
    applied_offset_ns_ = line;
  } else {
    const double step = options_.max_slew * 1000.0 * std::max(0.0, d - last_mapped_us_);
    applied_offset_ns_ += std::clamp(line - applied_offset_ns_, -step, step);
  }
  have_applied_ = true;
  last_mapped_us_ = std::max(last_mapped_us_, d);
  const double utc = d * 1000.0 + applied_offset_ns_;
  auto result = static_cast<std::int64_t>(std::llround(utc));
  result = std::max(result, last_output_ns_ + 1);
  last_output_ns_ = result;
  return result;
}

}  // namespace rams::host
