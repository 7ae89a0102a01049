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
  // Is σ honest? Over measuring samples that carry an angle (not awaiting_stop):
  double coverage = 0;          // share with |error| ≤ 2σ (≥ 0.95 wanted; 0.954 for a Gaussian)
  double nees = 0;              // mean of error²/σ² (1 for an honest σ)
  std::size_t unmarked_jumps = 0;  // samples whose angle changed by > 5σ more than the truth did, with no bit of
                                   //   jump_explained saying why
  std::vector<StopError> stops;
};

// The status bits that say why θ may move by more than 5σ in one sample (types.hpp): a step at a stop, a gap, a
// refused or saturated input, and an onset rollback (the stop's last updates undone at once, so θ drops the
// onset's α r it had taken in). A jump with none of them is unmarked.
inline constexpr uint16_t jump_explained =
    core::step_detected | core::gap | core::input_rejected | core::saturated | core::onset_rolled_back;

const char* modeName(core::EstimatorMode mode);

// A rough logger's rows from a 1 kHz stream: windows of 1000/f ms, f between 100 and 170 Hz (slowly varying)
// with ±1 ms jitter per step, each row the mean of its window's samples (a sensor's decimation filter, so the
// noise is that of the lower rate) stamped at the window's centre; about 2 % of rows start a run of 2–3 held
// rows (the previous IMU values repeated with new times); one 64 ms gap of missing rows in the measuring phase.
std::vector<sim::SimSample<double>> roughen(const std::vector<sim::SimSample<double>>& stream, uint64_t seed);

// The simulated stream is shared by the modes: generate it once per seed (rough scenarios: roughened).
std::vector<sim::SimSample<double>> simulate(const Scenario& scenario, uint64_t seed, Eigen::Vector3d& axis_true);

// smooth: pass 2 as `ramsctl replay --smooth` (the forward pass, then the smoother over it).
RunResult evaluate(const Scenario& scenario, const std::vector<sim::SimSample<double>>& stream,
                   const Eigen::Vector3d& axis_true, core::EstimatorMode mode, bool smooth = false);

}  // namespace rams::bench
