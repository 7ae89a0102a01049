#include "replay.hpp"

#include <algorithm>
#include <vector>

namespace rams::ramsctl {

core::CalibrationResult<double> calibrateOffline(std::span<const Sample> samples,
                                                 const core::AngleEngineParams<double>& params) {
  core::AngleEngineParams<double> offline = params;
  offline.calibration.positions_needed = 0;  // use every stop of the file, not just the first three
  core::AngleEngine<double> engine(offline);
  engine.startCalibration();
  for (const Sample& sample : samples) engine.update(sample);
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

core::AxisEstimate<double> axisFromVector(const Eigen::Vector3d& axis) {
  core::AxisEstimate<double> estimate;
  estimate.v = axis.normalized();  // its sign says which way is positive (paper mode applies §2.1 itself)
  estimate.centre.setZero();
  return estimate;
}

}  // namespace rams::ramsctl
