// The offline smoother of `ramsctl replay --smooth` (ramsctl/smoother.hpp) against the live pass, on the
// project's simulator with the truth known: a sweep with slow-onset moves and a lever arm.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "replay.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::ramsctl {
namespace {

constexpr double deg = 3.14159265358979323846 / 180;

struct Score {
  double dynamic_rmse_deg = 0, static_rmse_deg = 0, coverage = 0;
  double moving_nees = 0;  // mean error²/σ² while moving
};

// A recording of the simulator (table4 axis 1, this lever arm), axis from the file's stops, as replay does.
Score replayProfile(const sim::MotionProfile& profile, const Eigen::Vector3d& lever_arm, uint64_t seed, bool smooth) {
  sim::Mounting mounting = sim::Mounting::table4(1);
  mounting.lever_arm = lever_arm;
  sim::ImuSimulator<double> simulator(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, seed);
  std::vector<sim::SimSample<double>> truth;
  std::vector<Sample> samples;
  sim::SimSample<double> s;
  while (simulator.next(s)) {
    truth.push_back(s);
    samples.push_back(s.imu);
  }
  core::AngleEngineParams<double> params;
  const core::CalibrationResult<double> calibration = calibrateOffline(samples, params);
  EXPECT_TRUE(calibration.accepted);
  Score score;
  std::size_t k = 0, moving = 0, still = 0, scored = 0, covered = 0;
  double zero = 0, moving_square = 0, still_square = 0, hold = 0, moving_nees = 0;
  bool zero_found = false;
  const auto sink = [&](const Sample&, const core::AngleOutput<double>& out) {
    const sim::SimSample<double>& t = truth[k++];
    hold = t.stationary_true ? hold + 1e-3 : 0;
    if (t.stationary_true && !zero_found) {
      zero = t.theta_true;
      zero_found = true;
    }
    if (t.phase != sim::Phase::measuring || !(out.status & core::zero_set) || (out.status & core::awaiting_stop))
      return;
    const double error = core::wrapAngle(out.theta - (t.theta_true - zero));
    ++scored;
    covered += std::abs(error) <= 2 * out.sigma;
    if (!t.stationary_true) {
      moving_square += error * error;
      moving_nees += error * error / (out.sigma * out.sigma);
      ++moving;
    } else if (hold > 0.2) {
      still_square += error * error;
      ++still;
    }
  };
  if (smooth)
    smoothWithAxis(samples, params, calibration.axis, sink);
  else
    runWithAxis(samples, params, calibration.axis, sink);
  score.dynamic_rmse_deg = std::sqrt(moving_square / static_cast<double>(std::max<std::size_t>(moving, 1))) / deg;
  score.static_rmse_deg = std::sqrt(still_square / static_cast<double>(std::max<std::size_t>(still, 1))) / deg;
  score.coverage = static_cast<double>(covered) / static_cast<double>(std::max<std::size_t>(scored, 1));
  score.moving_nees = moving_nees / static_cast<double>(std::max<std::size_t>(moving, 1));
  return score;
}

// The §7-like sweep at 40 °/s peak with a 0.15 m lever arm.
Score replaySweep(uint64_t seed, bool smooth) {
  sim::MotionProfile profile;
  profile.addCalibration(1.0, 40 * deg);
  profile.add({0, 1.0, 40 * deg, false});
  profile.addSweep(-60 * deg, 60 * deg, 10 * deg, 1.0, 40 * deg);
  return replayProfile(profile, {0, 0, 0.15}, seed, smooth);
}

TEST(Smoother, GivenASweepThenTheSmootherBeatsTheLivePassWhileMovingAndStaysHonest) {
  for (uint64_t seed = 1; seed <= 2; ++seed) {
    const Score live = replaySweep(seed, false);
    const Score smoothed = replaySweep(seed, true);
    // The future helps most while moving (the bench: about half the live dynamic error).
    EXPECT_LT(smoothed.dynamic_rmse_deg, 0.8 * live.dynamic_rmse_deg) << seed;
    EXPECT_LT(smoothed.dynamic_rmse_deg, 0.015) << seed;
    // At the stops the live filter has already averaged the accelerometer: no worse than static targets.
    EXPECT_LT(smoothed.static_rmse_deg, 0.012) << seed;
    EXPECT_GE(smoothed.coverage, 0.9) << seed;
  }
}

TEST(Smoother, GivenAChirpWithoutFlutterThenTheSmoothedSigmaCountsTheRateSlopeNoiseOnce) {
  // GIVEN the bench's chirp without flutter, 30 s with no rest at 0.3 m lever arm: consecutive moving updates share
  // their rate-slope windows, which the filter carries as the state u and the smoother as u's row of F
  // (lever_model.hpp, AngleEngineState::Trace::rate_noise_row).
  sim::MotionProfile profile;
  profile.addCalibration(1.0, 30 * deg);
  profile.add({0, 1.0, 30 * deg, false});
  profile.tail = sim::Tail{sim::TailKind::chirp, 30, 15 * deg, 0.2, 3.0, 1.0, 0};
  for (uint64_t seed = 1; seed <= 2; ++seed) {
    // WHEN it is replayed live and smoothed
    const Score live = replayProfile(profile, {0, 0, 0.3}, seed, false);
    const Score smoothed = replayProfile(profile, {0, 0, 0.3}, seed, true);
    // THEN the smoothed σ is honest while moving (the band; 0.58 and more here) and the smoothed angle beats
    // the live one. A smoother that leaves u's row of F out (the identity there) runs back over another model than
    // its filter's: NEES ~2·10⁵ and the smoothed angle ~3× worse than the live one on this chirp.
    EXPECT_GT(smoothed.moving_nees, 0.5) << seed;
    EXPECT_LT(smoothed.moving_nees, 2.0) << seed;
    EXPECT_LT(smoothed.dynamic_rmse_deg, 0.8 * live.dynamic_rmse_deg) << seed;
  }
}

}  // namespace
}  // namespace rams::ramsctl
