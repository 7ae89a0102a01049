#include "evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <random>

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
  return scenario.rough ? roughen(stream, seed) : stream;
}

std::vector<sim::SimSample<double>> roughen(const std::vector<sim::SimSample<double>>& stream, uint64_t seed) {
  std::mt19937_64 random(seed * 7919 + 17);
  std::uniform_int_distribution<int> jitter(-1, 1);       // ms
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<sim::SimSample<double>> rows;
  if (stream.size() < 2) return stream;
  const double period = stream[1].imu.t - stream[0].imu.t;  // s, the simulator's step (1 ms)
  const long jitter_steps = std::max(1L, std::lround(0.001 / period));
  // The gap: 64 ms of rows missing, at 60 % of the measuring phase.
  std::size_t first_measuring = 0;
  while (first_measuring < stream.size() && stream[first_measuring].phase != sim::Phase::measuring) ++first_measuring;
  const double measuring_start = first_measuring < stream.size() ? stream[first_measuring].imu.t : 0;
  const double gap_start = measuring_start + 0.6 * (stream.back().imu.t - measuring_start);
  const double gap_end = gap_start + 0.064;
  const double drift_phase = 6.283185307179586 * unit(random);
  int held = 0;
  std::size_t k = 0;
  while (k < stream.size()) {
    const double t = stream[k].imu.t;
    const double rate = 135 + 35 * std::sin(6.283185307179586 * t / 7.0 + drift_phase);  // Hz, 100..170
    const long window = std::max(1L, std::lround(1.0 / (rate * period)) + jitter_steps * jitter(random));
    const std::size_t end = std::min(stream.size(), k + static_cast<std::size_t>(window));
    sim::SimSample<double> row = stream[end - 1];
    row.imu.accel.setZero();
    row.imu.gyro.setZero();
    row.imu.t = 0;
    row.theta_true = 0;
    row.rate_true = 0;
    bool stationary = true;
    for (std::size_t i = k; i < end; ++i) {
      row.imu.accel += stream[i].imu.accel;
      row.imu.gyro += stream[i].imu.gyro;
      row.imu.t += stream[i].imu.t;
      row.theta_true += stream[i].theta_true;
      row.rate_true += stream[i].rate_true;
      stationary = stationary && stream[i].stationary_true;
    }
    const double n = static_cast<double>(end - k);
    row.imu.accel /= n;
    row.imu.gyro /= n;
    row.imu.t /= n;
    row.theta_true /= n;
    row.rate_true /= n;
    row.stationary_true = stationary;
    k = end;
    if (row.imu.t >= gap_start && row.imu.t < gap_end) continue;
    if (held > 0 && !rows.empty()) {
      row.imu.accel = rows.back().imu.accel;
      row.imu.gyro = rows.back().imu.gyro;
      --held;
    } else if (unit(random) < 0.02) {
      held = 2 + static_cast<int>(unit(random) * 2);  // the next 2-3 rows repeat this one
    }
    rows.push_back(row);
  }
  return rows;
}

RunResult evaluate(const Scenario& scenario, const std::vector<sim::SimSample<double>>& stream,
                   const Eigen::Vector3d& axis_true, core::EstimatorMode mode, bool smooth) {
  std::vector<core::ImuSample<double>> imu;
  imu.reserve(stream.size());
  std::size_t calibration_samples = 0;
  for (const auto& sample : stream) {
    imu.push_back(sample.imu);
    if (sample.phase == sim::Phase::calibrating) calibration_samples = imu.size();
  }
  core::AngleEngineParams<double> params;
  params.mode = mode;
  params.sensor.sample_rate = ramsctl::estimateSampleRate(imu);  // as ramsctl replay does
  // The accelerometer's bias random walk is a sensor figure the engine cannot measure at stops (a drift common to
  // a stop): it is told the simulated sensor's, as a user sets their datasheet's (only improved mode uses it).
  params.sensor.accel_bias_walk = scenario.errors.accel.bias_random_walk;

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
  std::size_t scored = 0, covered = 0;
  double nees_sum = 0;
  bool has_previous = false;
  double previous_theta = 0, previous_true = 0, previous_sigma = 0;
  const auto score = [&](const core::ImuSample<double>&, const auto& output) {
    const auto& truth = stream[k++];
    const bool has_angle = (output.status & core::axis_valid) && !(output.status & core::awaiting_stop);
    if (has_angle && truth.phase == sim::Phase::measuring && zero_found) {
      const double error = wrapDegrees((output.theta - (truth.theta_true - zero_true)) / sim::degree) * sim::degree;
      const double sigma = std::max(output.sigma, 1e-12);
      ++scored;
      covered += std::abs(error) <= 2 * sigma;
      nees_sum += error * error / (sigma * sigma);
      if (has_previous && !(output.status & jump_explained)) {
        const double change = wrapDegrees((output.theta - previous_theta - (truth.theta_true - previous_true)) /
                                          sim::degree) * sim::degree;
        if (std::abs(change) > 5 * std::max(sigma, previous_sigma)) ++result.unmarked_jumps;
      }
      has_previous = true;
      previous_theta = output.theta;
      previous_true = truth.theta_true;
      previous_sigma = sigma;
    } else {
      has_previous = false;
    }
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
  };
  if (smooth)
    ramsctl::smoothWithAxis(imu, params, calibration.axis, score);
  else
    ramsctl::runWithAxis(imu, params, calibration.axis, score);
  result.static_rmse_deg = static_count ? std::sqrt(static_square / static_count) : NAN;
  result.dynamic_rmse_deg = dynamic_count ? std::sqrt(dynamic_square / dynamic_count) : NAN;
  result.coverage = scored ? static_cast<double>(covered) / static_cast<double>(scored) : NAN;
  result.nees = scored ? nees_sum / static_cast<double>(scored) : NAN;
  for (std::size_t i = 0; i < scenario.profile.count; ++i) {
    if (scenario.profile.stops[i].calibration) continue;
    result.stops.push_back({scenario.profile.stops[i].angle / sim::degree, stop_max[i]});
  }
  return result;
}

}  // namespace rams::bench
