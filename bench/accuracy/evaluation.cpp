#include "evaluation.hpp"

#include <algorithm>
#include <cmath>

#include "replay.hpp"

namespace rams::bench {
namespace {

constexpr double settle_time = 0.2;  // s after a stop begins before its samples count as static

double wrapDegrees(double angle) {
  angle = std::fmod(angle, 360.0);
  if (angle > 180) angle -= 360;
  if (angle <= -180) angle += 360;
  return angle;
}

}  // namespace

const char* modeName(core::EstimatorMode mode) {
  switch (mode) {
    case core::EstimatorMode::paper: return "paper";
    case core::EstimatorMode::improved: return "improved";
    case core::EstimatorMode::cao: return "cao";
  }
  return "?";
}

std::vector<sim::SimSample<double>> simulate(const Scenario& scenario, uint64_t seed, Eigen::Vector3d& axis_true) {
  sim::ImuSimulator<double> simulator(scenario.mounting, scenario.errors, scenario.profile, seed);
  axis_true = simulator.axisTrue();
  std::vector<sim::SimSample<double>> stream;
  sim::SimSample<double> sample;
  while (simulator.next(sample)) stream.push_back(sample);
  return stream;
}

RunResult evaluate(const Scenario& scenario, const std::vector<sim::SimSample<double>>& stream,
                   const Eigen::Vector3d& axis_true, core::EstimatorMode mode) {
  std::vector<core::ImuSample<double>> imu;
  imu.reserve(stream.size());
  std::size_t calibration_samples = 0;
  for (const auto& sample : stream) {
    imu.push_back(sample.imu);
    if (sample.phase == sim::Phase::calibrating) calibration_samples = imu.size();
  }
  core::AngleEngineParams<double> params;
  params.mode = mode;

  RunResult result;
  const auto calibration =
      ramsctl::calibrateOffline(std::span(imu).first(calibration_samples), params);
  result.axis_error_deg = std::acos(std::clamp(calibration.axis.v.dot(axis_true), -1.0, 1.0)) / sim::degree;
  result.calibrated = calibration.accepted;
  if (!calibration.accepted) {
    result.rejection = core::describe(calibration.reason);
    return result;
  }

  std::vector<double> stop_max(scenario.profile.count, 0.0);
  double static_square = 0, dynamic_square = 0;
  std::size_t static_count = 0, dynamic_count = 0;
  double zero_true = 0;
  bool zero_found = false;
  double hold_start = 0;
  bool previous_stationary = false;
  std::size_t k = 0;
  ramsctl::runWithAxis(imu, params, calibration.axis, [&](const core::ImuSample<double>&, const auto& output) {
    const auto& truth = stream[k++];
    if (truth.stationary_true && !previous_stationary) hold_start = truth.imu.t;
    previous_stationary = truth.stationary_true;
    if (truth.stationary_true && !zero_found) {
      zero_true = truth.theta_true;
      zero_found = true;
    }
    if (truth.phase != sim::Phase::measuring) return;
    const double error = wrapDegrees((output.theta - (truth.theta_true - zero_true)) / sim::degree);
    if (!truth.stationary_true) {
      dynamic_square += error * error;
      ++dynamic_count;
    } else if (truth.imu.t - hold_start >= settle_time - 1e-9) {
      static_square += error * error;
      ++static_count;
      result.static_max_deg = std::max(result.static_max_deg, std::abs(error));
      stop_max[truth.stop_index] = std::max(stop_max[truth.stop_index], std::abs(error));
    }
  });
  result.static_rmse_deg = static_count ? std::sqrt(static_square / static_count) : NAN;
  result.dynamic_rmse_deg = dynamic_count ? std::sqrt(dynamic_square / dynamic_count) : NAN;
  for (std::size_t i = 0; i < scenario.profile.count; ++i) {
    if (scenario.profile.stops[i].calibration) continue;
    result.stops.push_back({scenario.profile.stops[i].angle / sim::degree, stop_max[i]});
  }
  return result;
}

}  // namespace rams::bench
