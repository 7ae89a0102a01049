#pragma once
// The two passes of `ramsctl replay`, shared with the benchmarks so that they measure exactly what the tool
// does. Pass 1 estimates the hinge axis from a whole recording with the engine's own calibration (offline:
// every sample is fed, then the result is taken); pass 2 runs a fresh engine with that axis over the
// recording, so the angle is zero at the first stationary position (the paper's convention).
#include <span>
#include <string>
#include <vector>

#include "rams/core/angle_engine.hpp"
#include "smoother.hpp"

namespace rams::ramsctl {

using Sample = core::ImuSample<double>;

// Pass 1 over every stationary position in samples. The result says whether the axis was accepted and why not.
core::CalibrationResult<double> calibrateOffline(std::span<const Sample> samples,
                                                 const core::AngleEngineParams<double>& params);

// The nominal rate the engine converts its time windows with: the median sample interval of the recording.
double estimateSampleRate(std::span<const Sample> samples);

// No usable stops: the hinge axis as the gyroscope's principal direction over the whole file, signed so that the
// first move is positive. `accepted` false (and `why` says so) when the file holds no rotation about one axis.
struct GyroAxis {
  bool accepted = false;
  core::AxisEstimate<double> axis{};
  double rotation_deg = 0;    // total rotation seen
  double off_axis_share = 1;  // share of the rate energy off the principal direction
  std::string why;
};
inline constexpr double max_off_axis_share = 0.1;
GyroAxis axisFromGyro(std::span<const Sample> samples, const core::AngleEngineParams<double>& params);

// An axis typed by a person (any length, any sign): unit length, §2.1 sign convention, no circle centre.
core::AxisEstimate<double> axisFromVector(const Eigen::Vector3d& axis);

// What real loggers write, made into what the engine expects (the engine itself stays as on the device):
//  - held rows: a run of 2-4 rows with identical IMU values (a logger that wrote a stale register) is no new
//    reading: the repeats get values interpolated in time between the readings around them (the rate on a cubic,
//    the specific force on a straight line); longer runs are kept as they are (noise-free data, or a sensor that
//    really reads the same);
//  - gaps longer than the engine's max_time_step and at most max_filled_gap: rows are filled in at the median
//    step, the rate by cubic Hermite interpolation (slopes from the neighbouring rows), the specific force
//    linearly, so the angle is integrated through the gap instead of clipped. Longer gaps stay gaps (status gap).
// A filled-in specific force that may be off by more than what the hinge model leaves out of a moving update
// (ImprovedParams::motion_model_sigma) is no reading, and pass 2 centres no moving update on it
// (AngleEngine::accelNotRead): a gap's rows, and held repeats where the straight line's error, h² |f''| / 8 from the
// rows around the run, is above it. While moving fast the line has neither the lever terms' curvature between the
// rows nor the vibration the sensor saw (bench chirp-rough, 2 % held runs: live dynamic RMSE 0.032° → 0.025°); at a
// stop or in a slow swing it is as good as a reading and is kept.
inline constexpr double max_filled_gap = 0.1;  // s
struct Repaired {
  std::vector<Sample> samples;         // what the engine is fed
  std::vector<std::size_t> source;     // per fed sample: index of the input row, or npos for a filled-in one
  std::vector<bool> accel_guessed;     // per fed sample: its specific force is no reading (see above)
  std::size_t held_rows = 0, filled_gaps = 0, filled_rows = 0;
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);
};
Repaired repairRecording(std::span<const Sample> samples, const core::AngleEngineParams<double>& params);

// Pass 2: sink(sample, output) for each input row, in order (filled-in rows are fed, not reported; the row after
// a filled gap carries the gap status bit).
// start_at_first_sample: the file has no usable stop, θ := 0 at its first sample (AngleEngine::startAtNextSample).
// record: when given, every fed sample (filled-in ones too) is added to it (the engine keeps its trace).
template <class Sink>
void runWithAxis(std::span<const Sample> samples, const core::AngleEngineParams<double>& params,
                 const core::AxisEstimate<double>& axis, Sink&& sink, bool start_at_first_sample = false,
                 ForwardRecord* record = nullptr) {
  core::AngleEngineParams<double> engine_params = params;
  if (record) engine_params.ekf.keep_trace = true;
  core::AngleEngine<double> engine(engine_params);
  engine.setAxis(axis);
  if (start_at_first_sample) engine.startAtNextSample();
  const Repaired repaired = repairRecording(samples, params);
  bool filled = false;
  for (std::size_t k = 0; k < repaired.samples.size(); ++k) {
    core::AngleOutput<double> output = engine.update(repaired.samples[k]);
    if (repaired.accel_guessed[k]) engine.accelNotRead();
    if (record) record->add(engine, repaired.samples[k].t, output);
    if (repaired.source[k] == Repaired::npos) {
      filled = true;
      continue;
    }
    if (filled) output.status |= core::gap;
    filled = false;
    sink(samples[repaired.source[k]], output);
  }
}

// Pass 2 of `replay --smooth`: the same forward pass, then the smoother over its record (smoother.hpp);
// sink(sample, output) with the smoothed θ and sigma (status bits as live).
template <class Sink>
void smoothWithAxis(std::span<const Sample> samples, const core::AngleEngineParams<double>& params,
                    const core::AxisEstimate<double>& axis, Sink&& sink, bool start_at_first_sample = false) {
  ForwardRecord record;
  std::vector<std::size_t> fed;  // per input row: its index in the record
  std::vector<uint16_t> status;  // per input row: the status the live pass reported (gap after a filled gap)
  fed.reserve(samples.size());
  status.reserve(samples.size());
  runWithAxis(
      samples, params, axis,
      [&](const Sample&, const core::AngleOutput<double>& output) {
        fed.push_back(record.size() - 1);
        status.push_back(output.status);
      },
      start_at_first_sample, &record);
  const std::vector<core::AngleOutput<double>> smoothed = record.smooth();
  for (std::size_t row = 0; row < fed.size(); ++row) {
    core::AngleOutput<double> output = smoothed[fed[row]];
    output.status = status[row];
    sink(samples[row], output);
  }
}

}  // namespace rams::ramsctl
