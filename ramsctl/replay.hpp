#pragma once
// The two passes of `ramsctl replay`, shared with the benchmarks so that they measure exactly what the tool
// does. Pass 1 estimates the hinge axis from a whole recording with the engine's own calibration (offline:
// every sample is fed, then the result is taken); pass 2 runs a fresh engine with that axis over the
// recording, so the angle is zero at the first stationary position (the paper's convention).
#include <span>

#include "rams/core/angle_engine.hpp"

namespace rams::ramsctl {

using Sample = core::ImuSample<double>;

// Pass 1 over every stationary position in samples. The result says whether the axis was accepted and why not.
core::CalibrationResult<double> calibrateOffline(std::span<const Sample> samples,
                                                 const core::AngleEngineParams<double>& params);

// The nominal rate the engine converts its time windows with: the median sample interval of the recording.
double estimateSampleRate(std::span<const Sample> samples);

// An axis typed by a person (any length, any sign): unit length, §2.1 sign convention, no circle centre.
core::AxisEstimate<double> axisFromVector(const Eigen::Vector3d& axis);

// Pass 2: sink(sample, output) for each sample, in order.
template <class Sink>
void runWithAxis(std::span<const Sample> samples, const core::AngleEngineParams<double>& params,
                 const core::AxisEstimate<double>& axis, Sink&& sink) {
  core::AngleEngine<double> engine(params);
  engine.setAxis(axis);
  for (const Sample& sample : samples) sink(sample, engine.update(sample));
}

}  // namespace rams::ramsctl
