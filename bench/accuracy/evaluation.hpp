#pragma once
// One benchmark run: simulate a scenario with one seed, estimate the axis from the calibration stops
// (pass 1 of ramsctl replay), run the engine with it over the whole stream (pass 2) and score it.
#include <cstdint>
#include <string>
#include <vector>

#include "rams/core/types.hpp"
#include "scenarios.hpp"

namespace rams::bench {

struct StopError {
  double angle_deg;      // nominal angle of the stop in the profile (-180 and 180 both appear)
  double max_error_deg;  // largest |error| over the stop's static samples
};

struct RunResult {
  bool calibrated = false;      // the engine accepted the calibration
  std::string rejection;        // why not, when not
  double static_rmse_deg = 0;   // truly stationary samples from 0.2 s after each measuring stop begins
  double static_max_deg = 0;
  double dynamic_rmse_deg = 0;  // samples while moving (measuring phase)
  double axis_error_deg = 0;    // angle between estimated and true axis
  std::vector<StopError> stops;
};

const char* modeName(core::EstimatorMode mode);

// The simulated stream is shared by the modes: generate it once per seed.
std::vector<sim::SimSample<double>> simulate(const Scenario& scenario, uint64_t seed, Eigen::Vector3d& axis_true);

RunResult evaluate(const Scenario& scenario, const std::vector<sim::SimSample<double>>& stream,
                   const Eigen::Vector3d& axis_true, core::EstimatorMode mode);

}  // namespace rams::bench
