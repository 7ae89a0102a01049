// Improved mode at the edges of a stop: the onset the detector sees late (rollback), the bias prior, the
// innovation gate and its re-anchoring. Each test compares against the truth of rams::sim or of a constructed
// stream, and where a mechanism can be switched off, against the engine without it.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "rams/core/angle_engine.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::core {
namespace {

constexpr double deg = 3.14159265358979323846 / 180;

struct Trace {
  double dynamic_rmse_deg = 0;
  double static_max_deg = 0;
  uint16_t status_seen = 0;
  // Samples of a move's first second where the detector still says stationary (the onset it sees late; not the
  // arriving tail, which carries the move's own error): how many, how many with |error| <= 2 sigma, and their
  // mean error² / sigma².
  std::size_t onset_samples = 0, onset_covered = 0;
  double onset_nees = 0;
  std::size_t still_onset_refusals = 0;  // onset_rate refusals while the surface is truly still (false alarms)
};

// Slow-onset moves (180° at 40 °/s peak: a min-jerk move from rest stays under the detector's rate threshold for
// ~0.3 s) with a 0.15 m lever arm, the true axis given, zero at the first stop. errors: ADXL355/BMI088 by default.
Trace runOnset(const AngleEngineParams<double>& params, uint64_t seed,
               const sim::SensorErrorModel& errors = sim::SensorErrorModel::adxl355Bmi088()) {
  sim::Mounting mounting = sim::Mounting::table4(1);
  mounting.lever_arm = {0, 0, 0.15};
  sim::MotionProfile profile;
  for (double angle : {0.0, 180.0, 0.0, -90.0, 90.0}) profile.add({angle * deg, 2.0, 40 * deg, false});
  sim::ImuSimulator<double> simulator(mounting, errors, profile, seed);
  AngleEngine<double> engine(params);
  AxisEstimate<double> axis;
  axis.v = simulator.axisTrue();
  engine.setAxis(axis);
  Trace trace;
  double square = 0;
  std::size_t moving = 0;
  double hold = 0, moved = 0;
  sim::SimSample<double> sample;
  while (simulator.next(sample)) {
    const AngleOutput<double> out = engine.update(sample.imu);
    trace.status_seen |= out.status;
    hold = sample.stationary_true ? hold + 1e-3 : 0;
    moved = sample.stationary_true ? 0 : moved + 1e-3;
    if (!(out.status & zero_set) || (out.status & awaiting_stop)) continue;
    const double error = wrapAngle(out.theta - sample.theta_true) / deg;
    if (!sample.stationary_true && out.stationary && moved < 1.0) {
      const double sigma = out.sigma / deg;
      ++trace.onset_samples;
      trace.onset_covered += std::abs(error) <= 2 * sigma;
      trace.onset_nees += error * error / (sigma * sigma);
    }
    if (sample.stationary_true && out.refusal == UpdateRefusal::onset_rate) ++trace.still_onset_refusals;
    if (!sample.stationary_true) {
      square += error * error;
      ++moving;
    } else if (hold > 0.2) {
      trace.static_max_deg = std::max(trace.static_max_deg, std::abs(error));
    }
  }
  trace.dynamic_rmse_deg = std::sqrt(square / static_cast<double>(std::max<std::size_t>(moving, 1)));
  if (trace.onset_samples > 0) trace.onset_nees /= static_cast<double>(trace.onset_samples);
  return trace;
}

TEST(MotionOnset, GivenSlowOnsetMovesThenRollbackKeepsTheBiasAndAngleOfTheStop) {
  // The rollback alone: without the moving accelerometer update (lever_model_test.cpp), which also corrects
  // what the onset did once the move is under way.
  AngleEngineParams<double> with;
  with.improved.moving_accel_update = false;
  with.improved.onset_rate_sigmas = 0;  // nor the onset-rate test, which rolls back before the detector does
  AngleEngineParams<double> without = with;
  without.improved.onset_lag = 0;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const Trace a = runOnset(with, seed);
    const Trace b = runOnset(without, seed);
    EXPECT_TRUE(a.status_seen & onset_rolled_back) << seed;
    EXPECT_FALSE(b.status_seen & onset_rolled_back) << seed;
    // The onset corrupts the moves without the rollback (the bench: 0.117° dynamic RMSE before, 0.017° after).
    EXPECT_LT(a.dynamic_rmse_deg, 0.6 * b.dynamic_rmse_deg) << seed;
    EXPECT_LT(a.dynamic_rmse_deg, 0.06) << seed;
    EXPECT_LT(a.static_max_deg, 0.04) << seed;
  }
}

// The rollback mends the filter only once the detector ends the stop, after the live output has gone out. The
// onset-rate test (ImprovedParams::onset_rate_sigmas) sees the rate along the axis leave its noise sooner: the
// live angle while the detector is late must then be honest (the onset's α r kept out of it), against the engine
// without the test, and a still surface must never trip it.
// The accelerometer without its residual bias: the given axis carries no circle centre, so a bias would be an
// error at every stop that sigma does not claim to hold (calibration does that; here only the onset is looked at).
TEST(MotionOnset, GivenSlowOnsetMovesThenTheLiveAngleIsHonestBeforeTheDetectorSeesTheMove) {
  AngleEngineParams<double> with;
  AngleEngineParams<double> without = with;
  without.improved.onset_rate_sigmas = 0;
  sim::SensorErrorModel errors = sim::SensorErrorModel::adxl355Bmi088();
  errors.accel.bias = 0;
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const Trace a = runOnset(with, seed, errors);
    const Trace b = runOnset(without, seed, errors);
    ASSERT_GT(a.onset_samples, 200u) << seed;  // the detector is late at every onset (~0.3 s of 180° moves)
    const double covered_with = static_cast<double>(a.onset_covered) / static_cast<double>(a.onset_samples);
    const double covered_without = static_cast<double>(b.onset_covered) / static_cast<double>(b.onset_samples);
    EXPECT_GT(covered_with, covered_without + 0.1) << seed;
    EXPECT_LT(a.onset_nees, 0.3 * b.onset_nees) << seed;
    EXPECT_TRUE(a.status_seen & onset_rolled_back) << seed;
    EXPECT_EQ(a.still_onset_refusals, 0u) << seed;
    EXPECT_LT(a.static_max_deg, 0.04) << seed;
    EXPECT_LE(a.dynamic_rmse_deg, b.dynamic_rmse_deg * 1.05) << seed;
  }
}

// The device moves the engine's time origin every second (AngleEngine::rebaseTime): the rollback and the
// stop's trimmed sums keep times too, so a run with rebasing must read exactly like one without.
TEST(MotionOnset, GivenTimeRebasedEverySecondThenRollbackAndTrimmingAreUnchanged) {
  sim::Mounting mounting = sim::Mounting::table4(1);
  mounting.lever_arm = {0, 0, 0.15};
  sim::MotionProfile profile;
  for (double angle : {0.0, 40.0, -20.0, 60.0}) profile.add({angle * deg, 1.5, 40 * deg, false});
  sim::ImuSimulator<double> simulator(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, 4);
  AxisEstimate<double> axis;
  axis.v = simulator.axisTrue();
  AngleEngine<double> plain, rebased;
  plain.setAxis(axis);
  rebased.setAxis(axis);
  double origin = 0, largest = 0;
  uint16_t seen = 0;
  sim::SimSample<double> sample;
  while (simulator.next(sample)) {
    if (sample.imu.t - origin >= 1.0) {
      origin += 1.0;
      rebased.rebaseTime(1.0);
    }
    ImuSample<double> shifted = sample.imu;
    shifted.t -= origin;
    const AngleOutput<double> a = plain.update(sample.imu), b = rebased.update(shifted);
    seen |= a.status;
    largest = std::max(largest, std::abs(a.theta - b.theta));
  }
  EXPECT_TRUE(seen & onset_rolled_back);
  EXPECT_LT(largest, 1e-9);
}

// A move's slow tail looks still to the detector while its tangential acceleration α r is in the accelerometer
// (0.5 m lever arm): a stop's means leave out its first zero_rate_settle (AngleEngine::settledSegment), so the
// calibration's circle and the zero keep it out. Measured at a 60° stop, outside the calibrated ±45°, where a
// bent circle shows most; the engine with no settle time (its means from the first still sample) against it.
double stopError(double settle, uint64_t seed) {
  sim::Mounting mounting = sim::Mounting::table4(2);
  mounting.lever_arm = {0, 0, 0.5};
  sim::MotionProfile profile;
  profile.addCalibration(1.0, 30 * deg);
  profile.add({0, 1.0, 30 * deg, false});
  profile.add({60 * deg, 2.0, 30 * deg, false});
  sim::ImuSimulator<double> simulator(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, seed);
  AngleEngineParams<double> params;
  params.improved.zero_rate_settle = settle;
  AngleEngine<double> engine(params);
  engine.startCalibration();
  double hold = 0, largest = 0, zero = 0;
  bool zero_found = false;
  sim::SimSample<double> sample;
  while (simulator.next(sample)) {
    const AngleOutput<double> out = engine.update(sample.imu);
    hold = sample.stationary_true ? hold + 1e-3 : 0;
    if (sample.stationary_true && !zero_found) {
      zero = sample.theta_true;
      zero_found = true;
    }
    if (sample.stationary_true && hold > 0.2 && std::abs(sample.theta_true - 60 * deg) < 1e-9)
      largest = std::max(largest, std::abs(wrapAngle(out.theta - (sample.theta_true - zero))) / deg);
  }
  EXPECT_TRUE(engine.calibrationResult().accepted) << describe(engine.calibrationResult().reason);
  return largest;
}

TEST(MotionOnset, GivenALeverArmAndSlowArrivalsThenTheStopsMeansLeaveTheArrivalOut) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const double settled = stopError(AngleEngineParams<double>{}.improved.zero_rate_settle, seed);
    const double whole = stopError(0, seed);
    EXPECT_LT(settled, 0.012) << seed;
    EXPECT_LT(settled, 0.6 * whole) << seed;
  }
}

// A constructed hinge: gravity in the plane normal to v = z, no lever arm, 1 kHz, ADXL355/BMI088 noise.
struct Hinge {
  std::mt19937_64 random{7};
  std::normal_distribution<double> normal{0.0, 1.0};
  double t = 0, theta = 0;
  double accel_sigma = 22.5e-6 * 9.80665 * std::sqrt(500.0), gyro_sigma = 0.014 * deg * std::sqrt(500.0);
  Vector3<double> gyro_bias{0.1 * deg, -0.05 * deg, 0.08 * deg};
  ImuSample<double> next(double rate, double accel_angle_offset = 0) {
    t += 1e-3;
    theta += rate * 1e-3;
    const double a = theta + accel_angle_offset;
    ImuSample<double> s;
    s.t = t;
    // Specific force of gravity seen from B turned by θ about z (sign as rotateBack: R(θ)ᵀ f₀, f₀ = g·x).
    s.accel = 9.80665 * Vector3<double>(std::cos(a), -std::sin(a), 0) +
              accel_sigma * Vector3<double>(normal(random), normal(random), normal(random));
    s.gyro = rate * Vector3<double>::UnitZ() + gyro_bias +
             gyro_sigma * Vector3<double>(normal(random), normal(random), normal(random));
    return s;
  }
};

AngleEngine<double> hingeEngine() {
  AngleEngine<double> engine;
  AxisEstimate<double> axis;
  axis.v = Vector3<double>::UnitZ();
  engine.setAxis(axis);
  return engine;
}

// 1 s at 0° (the zero, final once the stop ends), a 10° move, then `hold` s at 10°.
AngleOutput<double> settle(Hinge& hinge, AngleEngine<double>& engine, int hold_ms) {
  AngleOutput<double> out;
  for (int k = 0; k < 1000; ++k) out = engine.update(hinge.next(0));
  for (int k = 0; k < 500; ++k) out = engine.update(hinge.next(20 * deg));
  for (int k = 0; k < hold_ms; ++k) out = engine.update(hinge.next(0));
  EXPECT_TRUE(engine.zeroReference().valid);
  return out;
}

TEST(MotionOnset, GivenSlowTurnTakenForAStopThenBiasStaysWithinTheSpecifiedLimit) {
  // The file starts with a 1.8 °/s turn: under the detector's threshold before it has learned a bias (0.5 °/s
  // + 1.5 °/s allowance), so the engine takes it for a stop. No gyro here has such a bias (the prior: 1.5 °/s):
  // neither the filter nor the detector may learn it. (Without the prior the detector learns 1.8 °/s, sees the
  // real stop that follows as a turn and the angle drifts by degrees.)
  const double limit = AngleEngineParams<double>{}.sensor.gyro_bias_limit;
  for (double rate_deg : {1.8, -1.8}) {
    Hinge hinge;
    AngleEngine<double> engine = hingeEngine();
    uint16_t seen = 0;
    UpdateRefusal reason = UpdateRefusal::none;
    AngleOutput<double> out;
    for (int k = 0; k < 3000; ++k) {
      out = engine.update(hinge.next(rate_deg * deg));
      seen |= out.status;
      if (out.refusal != UpdateRefusal::none) reason = out.refusal;
    }
    EXPECT_TRUE(seen & zero_rate_refused) << rate_deg;
    EXPECT_EQ(reason, UpdateRefusal::bias_prior) << rate_deg;
    EXPECT_LE(std::abs(out.bias_along_axis), limit) << rate_deg;
    // Then a real stop, a 10° move (the zero, taken over the turn and the stop, is final) and a stop, and a
    // 60° move: the angle follows the truth (compare changes: the zero's place on the turn is arbitrary).
    for (int k = 0; k < 1500; ++k) out = engine.update(hinge.next(0));
    for (int k = 0; k < 500; ++k) out = engine.update(hinge.next(20 * deg));
    for (int k = 0; k < 1500; ++k) out = engine.update(hinge.next(0));
    EXPECT_LE(std::abs(out.bias_along_axis), limit) << rate_deg;
    const double before = out.theta_unwrapped, truth_before = hinge.theta;
    for (int k = 0; k < 2000; ++k) out = engine.update(hinge.next(30 * deg));
    for (int k = 0; k < 1500; ++k) out = engine.update(hinge.next(0));
    EXPECT_NEAR((out.theta_unwrapped - before) / deg, (hinge.theta - truth_before) / deg, 0.05) << rate_deg;
  }
}

TEST(MotionOnset, GivenBriefBumpAtAStopThenAccelerometerIsRefusedAndAngleHolds) {
  Hinge hinge;
  AngleEngine<double> engine = hingeEngine();
  AngleOutput<double> out = settle(hinge, engine, 2000);
  const double held = out.theta, sigma = out.sigma;
  uint16_t seen = 0;
  UpdateRefusal reason = UpdateRefusal::none;
  // 60 ms of a 0.3° disturbance in the accelerometer's angle (a knock; the gyro sees nothing).
  for (int k = 0; k < 60; ++k) {
    out = engine.update(hinge.next(0, 0.3 * deg));
    seen |= out.status;
    if (out.refusal != UpdateRefusal::none) reason = out.refusal;
  }
  EXPECT_TRUE(seen & accel_refused);
  EXPECT_EQ(reason, UpdateRefusal::accel_innovation);
  EXPECT_FALSE(seen & step_detected);
  EXPECT_LT(std::abs(out.theta - held), 3 * sigma + 0.002 * deg);
}

TEST(MotionOnset, GivenPersistentDisagreementAtAStopThenAngleIsReAnchoredWithAStatusBit) {
  // The accelerometer now says 0.5° elsewhere for good (what a wrong σ would look like to the gate): after
  // reanchor_after of refusals the engine takes it, and the step it makes is marked.
  Hinge hinge;
  AngleEngine<double> engine = hingeEngine();
  AngleOutput<double> previous;
  AngleOutput<double> out = settle(hinge, engine, 2000);
  const double start = out.theta;
  bool marked = false;
  double largest_unmarked = 0;
  for (int k = 0; k < 1000; ++k) {
    previous = out;
    out = engine.update(hinge.next(0, 0.5 * deg));
    const double change = std::abs(out.theta - previous.theta);
    if (out.status & step_detected) marked = true;
    else largest_unmarked = std::max(largest_unmarked, change / std::max(out.sigma, previous.sigma));
  }
  EXPECT_TRUE(marked);
  EXPECT_LT(largest_unmarked, 5.0);
  EXPECT_NEAR((out.theta - start) / deg, 0.5, 0.02);
}

// The detector takes the arriving move's slow tail for the stop: the stop's first 30 ms of detected rest carry
// 0.15° of the tail's α r in the accelerometer (the gyro sees nothing), and the filter, its σ shrinking as it takes
// them, then refuses the stop's good readings. Refused arrival_refusals times in a row early in the stop, its
// updates so far are undone (onset_rolled_back): 0.2 s into the stop the angle holds the truth, where the engine
// without the rollback is still refusing (it re-anchors only after reanchor_after).
double arrivalError(int arrival_refusals, uint16_t& seen) {
  Hinge hinge;
  AngleEngineParams<double> params;
  params.improved.arrival_refusals = arrival_refusals;
  AngleEngine<double> engine(params);
  AxisEstimate<double> axis;
  axis.v = Vector3<double>::UnitZ();
  engine.setAxis(axis);
  AngleOutput<double> out = settle(hinge, engine, 0);
  seen = 0;
  int detected = 0;
  for (int k = 0; k < 200; ++k) {
    out = engine.update(hinge.next(0, detected < 30 ? 0.15 * deg : 0));
    detected += out.stationary;
    seen |= out.status;
  }
  EXPECT_GE(detected, 100);  // the stop was seen, and its tail was in the accelerometer
  return std::abs(wrapAngle(out.theta - hinge.theta)) / deg;
}

TEST(MotionOnset, GivenAnArrivalTailInTheStopsFirstReadingsThenTheyAreUndone) {
  uint16_t seen = 0, seen_without = 0;
  const double error = arrivalError(AngleEngineParams<double>{}.improved.arrival_refusals, seen);
  const double without = arrivalError(0, seen_without);
  EXPECT_TRUE(seen & onset_rolled_back);
  EXPECT_FALSE(seen_without & onset_rolled_back);
  EXPECT_LT(error, 0.015);   // 0.004° here
  EXPECT_GT(without, 0.04);  // 0.058° here
}

}  // namespace
}  // namespace rams::core
