#include "replay.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

namespace rams::ramsctl {

core::CalibrationResult<double> calibrateOffline(std::span<const Sample> samples,
                                                 const core::AngleEngineParams<double>& params) {
  core::AngleEngineParams<double> offline = params;
  offline.calibration.positions_needed = 0;  // use every stop of the file, not just the first three
  core::AngleEngine<double> engine(offline);
  engine.startCalibration();
  for (const Sample& sample : repairRecording(samples, params).samples) engine.update(sample);
  engine.finishCalibration();
  return engine.calibrationResult();
}

double estimateSampleRate(std::span<const Sample> samples) {
  if (samples.size() < 2) return 1000;
  std::vector<double> steps;
  const std::size_t stride = std::max<std::size_t>(1, samples.size() / 10000);
  for (std::size_t k = stride; k < samples.size(); k += stride) steps.push_back(samples[k].t - samples[k - 1].t);
  std::nth_element(steps.begin(), steps.begin() + static_cast<long>(steps.size() / 2), steps.end());
  return 1.0 / steps[steps.size() / 2];
}

namespace {

bool sameReading(const Sample& a, const Sample& b) { return a.accel == b.accel && a.gyro == b.gyro; }

// The rate between rows a and b (h = b.t - a.t apart) at fraction s of the way: cubic Hermite through both with
// the slopes da, db at their ends ((rad/s)/s), so that a fast oscillation's curvature is kept (a straight line
// between the rows cuts it: at 3 Hz and ±15° over 30 ms, 0.2° of angle).
Eigen::Vector3d hermiteRate(const Sample& a, const Sample& b, const Eigen::Vector3d& da, const Eigen::Vector3d& db,
                            double s) {
  const double h = b.t - a.t;
  const double h00 = (1 + 2 * s) * (1 - s) * (1 - s), h10 = s * (1 - s) * (1 - s);
  const double h01 = s * s * (3 - 2 * s), h11 = s * s * (s - 1);
  return h00 * a.gyro + h10 * h * da + h01 * b.gyro + h11 * h * db;
}
// The rate's slope at row `at` from the rows before and after it ((rad/s)/s): the derivative of the parabola
// through the three (exact to second order on uneven steps, where a one-sided difference is off by h ω'').
Eigen::Vector3d slope(const Sample& before, const Sample& at, const Sample& after) {
  const double h0 = std::max(at.t - before.t, 1e-9), h1 = std::max(after.t - at.t, 1e-9);
  return (-h1 / (h0 * (h0 + h1))) * before.gyro + ((h1 - h0) / (h0 * h1)) * at.gyro +
         (h0 / (h1 * (h0 + h1))) * after.gyro;
}
// The second derivative of the parabola through three values at times t0 < t1 < t2 (per s²).
Eigen::Vector3d curvature(double t0, const Eigen::Vector3d& y0, double t1, const Eigen::Vector3d& y1, double t2,
                          const Eigen::Vector3d& y2) {
  const double h0 = std::max(t1 - t0, 1e-9), h1 = std::max(t2 - t1, 1e-9);
  return 2 * ((y2 - y1) / h1 - (y1 - y0) / h0) / (h0 + h1);
}
// The chord's slope where a row has no neighbour on one side.
Eigen::Vector3d slope(const Sample& from, const Sample& to) {
  return (to.gyro - from.gyro) / std::max(to.t - from.t, 1e-9);
}

// The held run [first, end) of identical readings that starts at `first`.
std::size_t runEnd(std::span<const Sample> samples, std::size_t first) {
  std::size_t end = first + 1;
  while (end < samples.size() && sameReading(samples[end], samples[first])) ++end;
  return end;
}
// A run of this many identical rows is a logger's stale register (its repeats are replaced); a longer one is kept.
bool repairedRun(std::size_t length) { return length >= 2 && length <= 4; }
// The first reading after row k: k + 1, or, where k starts a held run that is repaired, the run's end (its
// repeats are no readings); samples.size() when there is none.
std::size_t nextReading(std::span<const Sample> samples, std::size_t k) {
  const std::size_t end = runEnd(samples, k);
  return repairedRun(end - k) && end < samples.size() ? end : k + 1;
}

}  // namespace

Repaired repairRecording(std::span<const Sample> samples, const core::AngleEngineParams<double>& params) {
  Repaired out;
  const std::size_t n = samples.size();
  // Held runs: [first, end) identical readings; the repeats (first+1 ..) are replaced when the run is 2-4 long.
  std::vector<Sample> rows(samples.begin(), samples.end());
  std::vector<bool> accel_guessed(n, false);
  for (std::size_t first = 0; first < n;) {
    const std::size_t end = runEnd(samples, first);
    const std::size_t length = end - first;
    if (repairedRun(length) && end < n) {
      // The repeats lie between the reading at `first` and the next distinct reading at `end`: the rate on the
      // cubic through both (slopes from the rows outside the run, or the chord where there is none), the
      // specific force on the straight line.
      const Sample& a = samples[first];
      const Sample& b = samples[end];
      // The row after b: the next reading, not a repeat of b when b starts a held run of its own (a repeat is b's
      // value at a later time: the parabola through it makes b's slope ~0 where the rate bends, and a 3 Hz swing's
      // rate then leaves the cubic by 5-15 °/s). (The row before is taken repaired: it may end a held run.)
      const std::size_t next = nextReading(samples, end);
      const Eigen::Vector3d da = first > 0 ? slope(rows[first - 1], a, b) : slope(a, b);
      const Eigen::Vector3d db = next < n ? slope(a, b, samples[next]) : slope(a, b);
      // The straight line's error in the middle, h² |f''| / 8, f'' from the parabolas through the run's ends and
      // the rows beside them: above what the hinge model leaves out of a moving update, the filled-in force is
      // no reading (Repaired::accel_guessed). At a stop, or in a slow swing, it is as good as one.
      double curved = 0;
      if (first > 0) {
        const Sample& before = rows[first - 1];
        curved = std::max(curved, curvature(before.t, before.accel, a.t, a.accel, b.t, b.accel).norm());
      }
      if (next < n) {
        const Sample& after = samples[next];
        curved = std::max(curved, curvature(a.t, a.accel, b.t, b.accel, after.t, after.accel).norm());
      }
      const bool guessed = (b.t - a.t) * (b.t - a.t) * curved / 8 > params.improved.motion_model_sigma;
      for (std::size_t k = first + 1; k < end; ++k) {
        const double w = (b.t - a.t) > 0 ? (samples[k].t - a.t) / (b.t - a.t) : 0.0;
        rows[k].accel = a.accel + w * (b.accel - a.accel);
        rows[k].gyro = hermiteRate(a, b, da, db, w);
        accel_guessed[k] = guessed;
      }
      out.held_rows += length - 1;
    }
    first = end;
  }
  const double step = 1.0 / params.sensor.sample_rate;
  out.samples.reserve(n);
  out.source.reserve(n);
  out.accel_guessed.reserve(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (k > 0) {
      const Sample& a = rows[k - 1];
      const Sample& b = rows[k];
      const double h = b.t - a.t;
      if (h > params.ekf.max_time_step && h <= max_filled_gap && k >= 2 && k + 1 < n) {
        // Cubic Hermite through the rates at both ends with slopes from the rows outside the gap.
        // (One-sided: a parabola through the far side of the gap would bend the slope more than it helps.)
        const Eigen::Vector3d da = slope(rows[k - 2], a);
        const Eigen::Vector3d db = slope(b, rows[k + 1]);
        const int count = static_cast<int>(std::ceil(h / step)) - 1;
        for (int i = 1; i <= count; ++i) {
          const double s = static_cast<double>(i) / (count + 1);
          Sample filled;
          filled.t = a.t + s * h;
          filled.gyro = hermiteRate(a, b, da, db, s);
          filled.accel = a.accel + s * (b.accel - a.accel);
          out.samples.push_back(filled);
          out.source.push_back(Repaired::npos);
          out.accel_guessed.push_back(true);
        }
        ++out.filled_gaps;
        out.filled_rows += static_cast<std::size_t>(std::max(count, 0));
      }
    }
    out.samples.push_back(rows[k]);
    out.source.push_back(k);
    out.accel_guessed.push_back(accel_guessed[k]);
  }
  return out;
}

GyroAxis axisFromGyro(std::span<const Sample> samples, const core::AngleEngineParams<double>& params) {
  GyroAxis result;
  core::GyroAxisAccumulator<double> accumulator;
  accumulator.reset();
  // The raw rate: the bias (≤ the sensor's limit) is below gyro_min_rate, the rate threshold of the sum.
  for (std::size_t k = 1; k < samples.size(); ++k) {
    const double dt = std::min(samples[k].t - samples[k - 1].t, params.ekf.max_time_step);
    if (dt > 0) accumulator.add(samples[k].gyro, dt, params.calibration.gyro_min_rate);
  }
  result.rotation_deg = accumulator.rotation() * 180 / 3.14159265358979323846;
  result.off_axis_share = accumulator.offAxisShare();
  const double needed_deg = params.calibration.gyro_min_rotation * 180 / 3.14159265358979323846;
  char text[256];
  if (result.rotation_deg < needed_deg) {
    std::snprintf(text, sizeof text, "the gyroscope shows no rotation (%.1f° in all faster than %.0f°/s, %.0f° needed)",
                  result.rotation_deg, params.calibration.gyro_min_rate * 180 / 3.14159265358979323846, needed_deg);
    result.why = text;
    return result;
  }
  if (result.off_axis_share > max_off_axis_share) {
    std::snprintf(text, sizeof text,
                  "the rotation is not about a single axis (%.0f %% of the gyro's rate energy is off its principal "
                  "direction, %.0f %% allowed)",
                  100 * result.off_axis_share, 100 * max_off_axis_share);
    result.why = text;
    return result;
  }
  result.accepted = true;
  result.axis.v = accumulator.axisAlongFirstMove();
  result.axis.centre.setZero();
  result.axis.from_gyro = true;
  return result;
}

core::AxisEstimate<double> axisFromVector(const Eigen::Vector3d& axis) {
  core::AxisEstimate<double> estimate;
  estimate.v = axis.normalized();  // its sign says which way is positive (paper mode applies §2.1 itself)
  estimate.centre.setZero();
  return estimate;
}

}  // namespace rams::ramsctl
