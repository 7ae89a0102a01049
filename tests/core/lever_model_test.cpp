// Improved mode while moving: the accelerometer update with the hinge's lever-arm terms (lever_model.hpp).
// Each test runs rams::sim (its model: gravity + θ̈ v×r + θ̇² v×(v×r) + flutter) with the true axis given, the
// zero at the first stop, and compares against the truth, or against the engine with the update switched off.
#include <cmath>
#include <algorithm>
#include <functional>
#include <vector>

#include <gtest/gtest.h>

#include "rams/core/angle_engine.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::core {
namespace {

constexpr double deg = 3.14159265358979323846 / 180;

struct Oscillation {
  sim::TailKind kind = sim::TailKind::chirp;
  double seconds = 30;
  Eigen::Vector3d lever_arm{0.0, 0.0, 0.3};
  double flutter = 0;  // m/s² at 35 Hz
  uint64_t seed = 1;
};

struct Outcome {
  double rmse_deg = 0, last_10s_rmse_deg = 0, max_deg = 0;
  double coverage = 0, nees = 0;  // over samples with an angle
  double sigma_rms_deg = 0;       // likewise
  uint16_t status_seen = 0;
  std::vector<std::pair<double, UpdateRefusal>> refusals;  // time, reason
  Vector3<double> lever_estimate = Vector3<double>::Zero(), lever_true = Vector3<double>::Zero();
};

// 1 s at 0° (the zero), then a ±15° chirp 0.2 → 3 Hz (or a swing released from 60°) with no rest.
// disturb(t, accel) may change a sample's specific force before the engine sees it.
Outcome oscillate(const Oscillation& o, const AngleEngineParams<double>& params,
              const std::function<void(double, Vector3<double>&)>& disturb = {}) {
  sim::Mounting mounting = sim::Mounting::table4(1);
  mounting.lever_arm = o.lever_arm;
  sim::MotionProfile profile;
  profile.add({0, 1.0, 30 * deg, false});
  if (o.kind == sim::TailKind::swing) profile.add({60 * deg, 1.0, 30 * deg, false});
  profile.tail = o.kind == sim::TailKind::chirp ? sim::Tail{sim::TailKind::chirp, o.seconds, 15 * deg, 0.2, 3.0, 1.0, 0}
                                                : sim::Tail{sim::TailKind::swing, o.seconds, 0, 0.5, 0, 0, 30.0};
  profile.flutter.amplitude = o.flutter;
  profile.flutter.frequency = 35;
  sim::ImuSimulator<double> simulator(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, o.seed);
  AngleEngine<double> engine(params);
  AxisEstimate<double> axis;
  axis.v = simulator.axisTrue();
  engine.setAxis(axis);
  Outcome run;
  double square = 0, last_square = 0, nees = 0, sigma_square = 0;
  std::size_t count = 0, last_count = 0, covered = 0;
  double end = 0;
  std::vector<sim::SimSample<double>> samples;
  sim::SimSample<double> sample;
  while (simulator.next(sample)) samples.push_back(sample);
  end = samples.back().imu.t;
  for (sim::SimSample<double> s : samples) {
    if (disturb) disturb(s.imu.t, s.imu.accel);
    const AngleOutput<double> out = engine.update(s.imu);
    run.status_seen |= out.status;
    if (out.refusal != UpdateRefusal::none) run.refusals.emplace_back(s.imu.t, out.refusal);
    if (!(out.status & zero_set) || (out.status & awaiting_stop) || s.stationary_true) continue;
    const double error = wrapAngle(out.theta - s.theta_true);
    square += error * error;
    ++count;
    if (s.imu.t > end - 10) {
      last_square += error * error;
      ++last_count;
    }
    run.max_deg = std::max(run.max_deg, std::abs(error) / deg);
    covered += std::abs(error) <= 2 * out.sigma;
    nees += error * error / (out.sigma * out.sigma);
    sigma_square += out.sigma * out.sigma;
  }
  run.sigma_rms_deg = std::sqrt(sigma_square / static_cast<double>(std::max<std::size_t>(count, 1))) / deg;
  run.rmse_deg = std::sqrt(square / static_cast<double>(std::max<std::size_t>(count, 1))) / deg;
  run.last_10s_rmse_deg = std::sqrt(last_square / static_cast<double>(std::max<std::size_t>(last_count, 1))) / deg;
  run.coverage = static_cast<double>(covered) / static_cast<double>(std::max<std::size_t>(count, 1));
  run.nees = nees / static_cast<double>(std::max<std::size_t>(count, 1));
  Vector3<double> e1, e2;
  planeBasis<double>(engine.axis().v, e1, e2);
  run.lever_estimate = engine.state().ekf.lever()(0) * e1 + engine.state().ekf.lever()(1) * e2;
  run.lever_true = perpendicularPart<double>(o.lever_arm, engine.axis().v);
  return run;
}

TEST(LeverModel, GivenAChirpOnAHingeWhenMovingThenTheLeverArmEstimateConverges) {
  for (const Eigen::Vector3d& lever : {Eigen::Vector3d(0, 0, 0.3), Eigen::Vector3d(0, 0.2, -0.1)}) {
    Oscillation o;
    o.seconds = 20;
    o.lever_arm = lever;
    const Outcome run = oscillate(o, {});
    // 1 cm of lever error is 0.03° of angle at this chirp's 3 Hz end; the sensor allows far less.
    EXPECT_LT((run.lever_estimate - run.lever_true).norm(), 0.01) << lever.transpose();
    EXPECT_GT(run.lever_true.norm(), 0.2);
  }
}

TEST(LeverModel, GivenAnImpactWhileMovingThenTheGateRefusesItAndSaysWhy) {
  Oscillation o;
  o.seconds = 20;
  // A knock: 30 ms of 6 m/s² along the sensor's x axis, 10 s into the chirp.
  const auto knock = [](double t, Vector3<double>& accel) {
    if (t >= 12.0 && t < 12.03) accel.x() += 6.0;
  };
  const Outcome knocked = oscillate(o, {}, knock);
  const Outcome clean = oscillate(o, {});
  // Misfits during the knock (its updates are delayed by the rate-slope window, 10 ms) and in all.
  const auto misfits = [](const Outcome& run, double from, double to) {
    return std::count_if(run.refusals.begin(), run.refusals.end(), [&](const auto& refusal) {
      return refusal.second == UpdateRefusal::lever_model_misfit && refusal.first >= from && refusal.first < to;
    });
  };
  EXPECT_TRUE(knocked.status_seen & accel_refused);
  EXPECT_GE(misfits(knocked, 12.0, 12.05), 2);
  EXPECT_EQ(misfits(clean, 12.0, 12.05), 0);
  // Without a knock the gate (chi-square 16, 2 degrees of freedom: 3e-4 per update) refuses almost nothing of
  // the 2,000 updates of 20 s.
  EXPECT_LE(misfits(clean, 0, 100), 5);
  // Refused, the knock does not pull the angle: the largest error stays as without it.
  EXPECT_LT(knocked.max_deg, clean.max_deg + 0.02);
}

TEST(LeverModel, GivenMinutesOfOscillationThenTheAngleStaysGravityReferenced) {
  AngleEngineParams<double> gyro_only;
  gyro_only.improved.moving_accel_update = false;
  for (const sim::TailKind kind : {sim::TailKind::chirp, sim::TailKind::swing}) {
    Oscillation o;
    o.kind = kind;
    // Three minutes of chirp; the swing decays (τ = 30 s) so that after 90 s it moves too slowly for the
    // detector to call it moving: then the stationary update, which has no lever terms, takes over.
    o.seconds = kind == sim::TailKind::chirp ? 180 : 90;
    o.flutter = kind == sim::TailKind::chirp ? 0.2 : 0.0;
    o.lever_arm = kind == sim::TailKind::chirp ? Eigen::Vector3d(0, 0, 0.3) : Eigen::Vector3d(0, 0, 0.5);
    const Outcome with = oscillate(o, {});
    const Outcome without = oscillate(o, gyro_only);
    // The gyro alone drifts (bias walk), the accelerometer holds the angle to gravity.
    EXPECT_LT(with.last_10s_rmse_deg, 0.1) << int(kind);
    EXPECT_LT(with.rmse_deg, 0.1) << int(kind);
    EXPECT_LT(with.last_10s_rmse_deg, 0.5 * without.last_10s_rmse_deg) << int(kind);
  }
}

// The chirp of the bench's scenario: 0.3 m lever arm, 0.2 m/s² flutter at 35 Hz.
Oscillation flutteringChirp(double seconds, uint64_t seed) {
  Oscillation o;
  o.seconds = seconds;
  o.flutter = 0.2;
  o.seed = seed;
  return o;
}

TEST(LeverModel, GivenAShortChirpThenSigmaCoversTheError) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const Outcome run = oscillate(flutteringChirp(20, seed), {});
    // 0.95 wanted; 20 s is short: the first seconds, with the lever arm still being learnt, weigh more than
    // in the bench's 60 s chirp (0.99 there).
    EXPECT_GE(run.coverage, 0.93) << seed;
    EXPECT_GT(run.nees, 0.2) << seed;
    EXPECT_LT(run.nees, 2.0) << seed;
  }
}

TEST(LeverModel, GivenAFlutterWhileMovingThenSigmaCountsItAsNarrowBandNotWhite) {
  // A 35 Hz flutter seen by an update every 10 ms changes sign from one update to the next: what reaches θ
  // through the filter's small gain is its power near zero frequency, below its per-update variance, which is
  // what the white figure (motion_max_anticorrelation 0) charges every update with.
  AngleEngineParams<double> white;
  white.improved.motion_max_anticorrelation = 0;
  for (uint64_t seed = 1; seed <= 2; ++seed) {
    const Outcome narrow = oscillate(flutteringChirp(40, seed), {});
    const Outcome as_white = oscillate(flutteringChirp(40, seed), white);
    // Sigma smaller (0.018-0.021° against 0.037° rms; without flutter 0.015°), the error no larger, still a promise.
    EXPECT_LT(narrow.sigma_rms_deg, 0.9 * as_white.sigma_rms_deg) << seed;
    EXPECT_LT(narrow.rmse_deg, 1.1 * as_white.rmse_deg) << seed;
    EXPECT_GE(narrow.coverage, 0.95) << seed;
  }
}

TEST(LeverModel, GivenAFlutterToneWhileMovingThenSigmaIsAboutWhatItIsWithoutTheFlutter) {
  // GIVEN the bench's chirp with its 35 Hz flutter and the same chirp (same seed) without it: a tone sampled by an
  // update every ~10 ms has almost no power near zero frequency, which is what the filter, averaging ~100 updates,
  // passes to θ, so the flutter adds little to the error (0.013-0.017° rms with it, 0.012-0.014° without).
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    Oscillation quiet = flutteringChirp(40, seed);
    quiet.flutter = 0;
    // WHEN the live engine runs over both
    const Outcome fluttering = oscillate(flutteringChirp(40, seed), {});
    const Outcome without = oscillate(quiet, {});
    // THEN σ with the flutter is at most 1.4 times σ without it (1.18-1.33 here: the innovations' lag-1 and lag-2
    // correlations as an AR(2), longRunRatio). As an AR(1) of the lag-1 correlation alone, which cannot express a
    // tone, the flutter was charged at ~0.3 of its variance and σ was 1.6-1.7 times that without it (0.025° rms
    // against 0.0154°; NEES 0.36-0.48).
    EXPECT_LT(fluttering.sigma_rms_deg, 1.4 * without.sigma_rms_deg) << seed;
    // and it still covers the error
    EXPECT_GT(fluttering.sigma_rms_deg, fluttering.rmse_deg) << seed;
    EXPECT_GE(fluttering.coverage, 0.95) << seed;
  }
}

TEST(LeverModel, GivenAChirpWithoutFlutterThenTheRateSlopeNoiseIsCountedOnceNotPerUpdate) {
  // GIVEN the bench's chirp (0.3 m lever arm) without flutter: the moving update's noise is then mostly that of the
  // rate slope α, whose "before" window is the last update's "after" window (lever_model.hpp).
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    Oscillation o;
    o.seconds = 40;
    o.seed = seed;
    // WHEN the live engine runs over it
    const Outcome run = oscillate(o, {});
    // THEN σ is about the error: 1.07-1.33 times its rms (NEES 0.88-1.21). With α's noise counted as new at every
    // update (u ignored) σ was 1.57-2.02 times the error's rms, 0.031° against 0.015-0.019°.
    EXPECT_GT(run.sigma_rms_deg, 0.8 * run.rmse_deg) << seed;
    EXPECT_LT(run.sigma_rms_deg, 1.45 * run.rmse_deg) << seed;
    EXPECT_GT(run.nees, 0.7) << seed;
    EXPECT_LT(run.nees, 1.6) << seed;
    // 0.95 wanted; 40 s is short (see GivenAShortChirpThenSigmaCoversTheError): 0.946-0.978 here.
    EXPECT_GE(run.coverage, 0.93) << seed;
  }
}

}  // namespace
}  // namespace rams::core
