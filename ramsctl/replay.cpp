#include "replay.hpp"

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

core::AxisEstimate<double> axisFromVector(const Eigen::Vector3d& axis) {
  core::AxisEstimate<double> estimate;
  estimate.v = axis.normalized();  // its sign says which way is positive (paper mode applies §2.1 itself)
  estimate.centre.setZero();
  return estimate;
}

}  // namespace rams::ramsctl
