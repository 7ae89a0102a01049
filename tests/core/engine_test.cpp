// The angle engine end to end on synthetic data: calibration, switching EKF, bias, centre, baseline, slip, zero.
#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "rams/core/angle_engine.hpp"
#include "synthetic_imu.hpp"

namespace rams::core {
namespace {

using testing::generate;
using testing::SyntheticConfig;
using testing::SyntheticSample;

struct Metrics {
  double static_rmse_deg = 0, static_max_deg = 0, dynamic_rmse_deg = 0;
  int static_samples = 0;
  uint16_t status_seen = 0;
};

SyntheticConfig adxlBmi(double elevation = 0) {
  SyntheticConfig c;
  c.elevation_deg = elevation;
  c.accel_sigma = 22.5e-6 * 9.80665 * 22.36;
  c.gyro_sigma = degrees(0.014) * 22.36;
  c.gyro_bias = Vector3<double>(degrees(0.3), degrees(-0.2), degrees(0.25));
  return c;
}

AngleEngineParams<double> paramsFor(EstimatorMode mode, double accel_density_ug = 22.5) {
  AngleEngineParams<double> p;
  p.mode = mode;
  p.sensor.accel_noise_density = accel_density_ug * 1e-6 * 9.80665;
  return p;
}

// Static = truly stationary from 0.2 s after a stop; dynamic = moving. Only once the axis is valid.
template <class S> Metrics run(AngleEngine<S>& engine, const std::vector<SyntheticSample>& data) {
  Metrics m;
  double sum_static = 0, sum_dynamic = 0;
  int hold = 0, moving = 0;
  for (const auto& s : data) {
    const AngleOutput<S> out = engine.update(testing::cast<S>(s.imu));
    m.status_seen |= out.status;
    hold = s.stationary ? hold + 1 : 0;
    if (!(out.status & axis_valid) || !(out.status & zero_set)) continue;
    const double error = wrapAngle(double(out.theta) - s.theta) * 180 / pi<double>;
    if (s.stationary && hold > 200) {
      sum_static += error * error;
      m.static_max_deg = std::max(m.static_max_deg, std::abs(error));
      ++m.static_samples;
    } else if (!s.stationary) {
      sum_dynamic += error * error;
      ++moving;
    }
  }
  m.static_rmse_deg = std::sqrt(sum_static / std::max(m.static_samples, 1));
  m.dynamic_rmse_deg = std::sqrt(sum_dynamic / std::max(moving, 1));
  return m;
}

TEST(Engine, GivenTheSection7ProtocolWithAdxl355Noise_WhenCalibratingOnline_ThenAxisAndAnglesMeetTheTargets) {
  const SyntheticConfig c = adxlBmi();
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  const Metrics m = run(engine, generate(c, testing::sweep(10, 1.0)));
  ASSERT_TRUE(engine.calibrationResult().accepted) << describe(engine.calibrationResult().reason);
  EXPECT_LT(axisAngleBetween<double>(engine.axis().v, c.axis) * 180 / pi<double>, 0.05);
  EXPECT_GT(m.static_samples, 20000);
  EXPECT_LT(m.static_rmse_deg, 0.010);
  EXPECT_LT(m.static_max_deg, 0.030);
  EXPECT_LT(m.dynamic_rmse_deg, 0.08);
  EXPECT_TRUE(m.status_seen & centre_estimated);
  EXPECT_FALSE(m.status_seen & slip_suspected);
}

TEST(Engine, GivenThePaperModeInItsSetting_WhenRunningTheSweep_ThenStaticErrorsStayBelowThePaperClaims) {
  SyntheticConfig c = adxlBmi();
  c.accel_sigma = 50e-6 * 9.80665 * 22.36;  // Table 3 noise, accelerometer calibrated
  AngleEngine<double> engine(paramsFor(EstimatorMode::paper, 50));
  engine.startCalibration();
  const Metrics m = run(engine, generate(c, testing::sweep(10, 1.0)));
  ASSERT_TRUE(engine.calibrationResult().accepted) << describe(engine.calibrationResult().reason);
  EXPECT_LT(m.static_rmse_deg, 0.02);
  EXPECT_LT(m.static_max_deg, 0.05);
}

TEST(Engine, GivenA50mgAccelBias_WhenTheCircleCentreIsModelled_ThenTheAngleIsNotCorruptedAsInThePaperModel) {
  SyntheticConfig c = adxlBmi();
  c.accel_sigma = 50e-6 * 9.80665 * 22.36;
  c.accel_bias = Vector3<double>(0.3, -0.35, 0.1);
  const auto data = generate(c, testing::sweep(10, 1.0));
  AngleEngine<double> with_centre(paramsFor(EstimatorMode::improved, 50));
  with_centre.startCalibration();
  const Metrics good = run(with_centre, data);
  AngleEngineParams<double> no_centre_params = paramsFor(EstimatorMode::improved, 50);
  no_centre_params.calibration.fit_centre = false;
  AngleEngine<double> no_centre(no_centre_params);
  no_centre.startCalibration();
  const Metrics bad = run(no_centre, data);
  EXPECT_LT(good.static_rmse_deg, 0.05);
  EXPECT_LT(good.static_max_deg, 0.15);
  EXPECT_GT(bad.static_rmse_deg, 0.5);
  const Vector3<double> recovered = perpendicularPart<double>(with_centre.axis().centre, c.axis);
  EXPECT_LT((recovered - perpendicularPart<double>(c.accel_bias, c.axis)).norm(), 1e-3 * 9.80665);
}

TEST(Engine, GivenAGyroBias_WhenStationaryPeriodsRecur_ThenTheFullBiasAndItsAxisComponentConverge) {
  const SyntheticConfig c = adxlBmi();
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  AngleOutput<double> last;
  for (const auto& s : generate(c, testing::sweep(30, 1.0))) last = engine.update(s.imu);
  EXPECT_NEAR(last.bias_along_axis, c.gyro_bias.dot(c.axis), degrees(0.01));
  EXPECT_LT((engine.state().ekf.bias() - c.gyro_bias).norm(), degrees(0.02));
  EXPECT_LT(last.sigma, degrees(0.01));
  EXPECT_GT(last.sigma, 0.0);
}

// The bias random walk the filter assumes is the datasheet's until the stops show more: each stop's zero-rate
// mean against the bias brought into it (AngleEngine::stopBiasInnovation).
TEST(Engine, GivenAGyroBiasWalkingFasterThanTheDatasheetSays_WhenStopsRecur_ThenTheFilterWidensItsBiasWalk) {
  const SyntheticConfig c = adxlBmi();
  std::vector<SyntheticSample> steady = generate(c, testing::sweep(5, 1.0));  // ~85 s of walk between stops
  std::vector<SyntheticSample> walking = steady;
  std::mt19937 rng(7);
  std::normal_distribution<double> normal(0.0, 1.0);
  const AngleEngineParams<double> params = paramsFor(EstimatorMode::improved);
  const double walk = 10 * params.sensor.gyro_bias_walk;  // rad/s/√s
  Vector3<double> drift = Vector3<double>::Zero();
  for (std::size_t k = 1; k < walking.size(); ++k) {
    const double dt = walking[k].imu.t - walking[k - 1].imu.t;
    drift += walk * std::sqrt(dt) * Vector3<double>(normal(rng), normal(rng), normal(rng));
    walking[k].imu.gyro += drift;
  }
  AngleEngine<double> steady_engine(params), walking_engine(params);
  steady_engine.startCalibration();
  walking_engine.startCalibration();
  for (const auto& s : steady) steady_engine.update(s.imu);
  for (const auto& s : walking) walking_engine.update(s.imu);
  const double datasheet = params.sensor.gyro_bias_walk * params.sensor.gyro_bias_walk;
  EXPECT_LT(steady_engine.state().bias_walk_excess, datasheet);  // a bias that keeps still adds (almost) nothing
  EXPECT_GT(walking_engine.state().bias_walk_excess, 10 * datasheet);  // 100x the variance: most of it found
}

// The accelerometer's bias random walk moves every reading of a stop alike, so no averaging removes it: sigma
// carries walk² (t - t₀) / r² from the zero's time on (AngleEngine::accelWalkVariance), beside the filter's own
// variance, which it leaves alone; paper mode has no such term.
TEST(Engine, GivenAnAccelerometerBiasWalk_WhenHoldingLongAfterTheZero_ThenSigmaGrowsByTheWalkSinceTheZero) {
  const SyntheticConfig c = adxlBmi();
  const std::vector<SyntheticSample> data = generate(c, {{0, 2}, {30, 60}});
  AxisEstimate<double> axis;
  axis.v = c.axis;
  for (EstimatorMode mode : {EstimatorMode::improved, EstimatorMode::paper}) {
    AngleEngineParams<double> walking = paramsFor(mode), still = walking;
    walking.sensor.accel_bias_walk = 10e-6 * 9.80665;  // m/s²/√s, the paper's Table 3 accelerometer
    still.sensor.accel_bias_walk = 0;
    AngleEngine<double> a(walking), b(still);
    a.setAxis(axis);
    b.setAxis(axis);
    AngleOutput<double> out_a, out_b;
    double zero_time = -1;
    for (const auto& s : data) {
      out_a = a.update(s.imu);
      out_b = b.update(s.imu);
      if (zero_time < 0 && (out_a.status & zero_set)) zero_time = s.imu.t;
    }
    ASSERT_GE(zero_time, 0);
    ASSERT_TRUE(out_a.stationary);
    EXPECT_EQ(a.state().ekf.covariance()(0, 0), b.state().ekf.covariance()(0, 0));  // the filter is untouched
    const double added = out_a.sigma * out_a.sigma - out_b.sigma * out_b.sigma;
    if (mode == EstimatorMode::paper) {
      EXPECT_EQ(added, 0.0);
      continue;
    }
    const double r = c.gravity * std::cos(degrees(c.elevation_deg));
    const double expected = walking.sensor.accel_bias_walk * walking.sensor.accel_bias_walk *
                            (data.back().imu.t - zero_time) / (r * r);
    EXPECT_NEAR(added, expected, 0.02 * expected);
    // 60 s of Table 3's walk is 0.0045°: as large as the 1 s stop's noise, so it matters to coverage.
    EXPECT_GT(std::sqrt(expected) / pi<double> * 180, 0.004);
  }
}

TEST(Engine, GivenAKnownAxis_WhenTheFilterStartsWithAnUnknownBias_ThenTheAngleConvergesAndStaysPut) {
  SyntheticConfig c = adxlBmi();
  c.gyro_bias *= 3;
  AngleEngine<double> engine(paramsFor(EstimatorMode::paper));
  AxisEstimate<double> axis;
  axis.v = c.axis;
  axis.axis_sigma = 0;
  engine.setAxis(axis);
  const Metrics m = run(engine, generate(c, {{0, 3}, {40, 3}, {-20, 3}}));
  EXPECT_LT(m.static_max_deg, 0.05);
}

TEST(Engine, GivenTheCaoBaseline_WhenStoppedAtPlus60_ThenItReadsPlus60LikeTheFilter) {
  const SyntheticConfig c = adxlBmi();
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {0, 1}, {60, 1}});
  for (EstimatorMode mode : {EstimatorMode::cao, EstimatorMode::improved, EstimatorMode::paper}) {
    AngleEngine<double> engine(paramsFor(mode));
    engine.startCalibration();
    AngleOutput<double> last;
    for (const auto& s : data) last = engine.update(s.imu);
    ASSERT_TRUE(last.status & axis_valid) << int(mode);
    EXPECT_NEAR(last.theta * 180 / pi<double>, 60.0, 0.2) << int(mode);
  }
}

TEST(Engine, GivenTheSensorSlipsAfterCalibration_WhenItMovesAboutAnotherAxis_ThenSlipIsSuspected) {
  SyntheticConfig c = adxlBmi();
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  AngleOutput<double> out;
  for (const auto& s : generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {0, 1}})) out = engine.update(s.imu);
  ASSERT_TRUE(engine.axisValid());
  EXPECT_FALSE(out.status & slip_suspected);
  SyntheticConfig slipped = c;
  slipped.axis = rotationMatrix<double>(degrees(12.0), Vector3<double>::UnitZ()) * c.axis;
  bool flagged = false;
  const double offset = engine.state().last_t + 0.001;
  for (auto s : generate(slipped, {{0, 1}, {40, 1}, {0, 1}})) {
    s.imu.t += offset;
    flagged = flagged || (engine.update(s.imu).status & slip_suspected);
  }
  EXPECT_TRUE(flagged);
}

TEST(Engine, GivenSetZeroAtThirtyDegrees_WhenTheSurfaceGoesToSixty_ThenItReadsThirty) {
  const SyntheticConfig c = adxlBmi();
  auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {30, 1.5}, {60, 1.5}});
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  AngleOutput<double> out;
  const std::size_t zero_at = data.size() - 1500 - 1875 - 500;  // inside the second stop at 30° (moves: 1.875 s)
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (i == zero_at) engine.setZero();
    out = engine.update(data[i].imu);
  }
  EXPECT_NEAR(out.theta * 180 / pi<double>, 30.0, 0.02);
  EXPECT_NEAR(out.theta_unwrapped * 180 / pi<double>, 30.0, 0.02);
}

TEST(Engine, GivenFloatArithmetic_WhenRunningTheSweep_ThenAccuracyMatchesDouble) {
  const SyntheticConfig c = adxlBmi();
  AngleEngineParams<float> p;
  AngleEngine<float> engine(p);
  engine.startCalibration();
  const Metrics m = run(engine, generate(c, testing::sweep(20, 1.0)));
  ASSERT_TRUE(engine.calibrationResult().accepted);
  EXPECT_LT(m.static_rmse_deg, 0.015);
  EXPECT_LT(m.static_max_deg, 0.04);
  EXPECT_LT(m.dynamic_rmse_deg, 0.1);
}

TEST(Engine, GivenAWholeRecording_WhenCalibratedOffline_ThenEveryStopIsUsedAndTheSecondPassIsAccurate) {
  SyntheticConfig c = adxlBmi();
  c.accel_bias = Vector3<double>(0.2, 0.3, -0.1);
  const auto data = generate(c, testing::sweep(30, 1.0, false));
  AngleEngineParams<double> p = paramsFor(EstimatorMode::improved);
  p.calibration.positions_needed = 0;
  AngleEngine<double> first(p);
  first.startCalibration();
  for (const auto& s : data) first.update(s.imu);
  const CalibrationResult<double> result = first.finishCalibration();
  ASSERT_TRUE(result.accepted) << describe(result.reason);
  EXPECT_GE(result.axis.positions_used, 12);
  EXPECT_TRUE(result.axis.centre_estimated);
  AngleEngine<double> second(paramsFor(EstimatorMode::improved));
  second.setAxis(result.axis);
  const Metrics m = run(second, data);
  EXPECT_LT(m.static_rmse_deg, 0.01);
}

TEST(Engine, GivenASteepAxis_WhenCalibratingOnline_ThenTheGyroAxisIsUsedAndFlagged) {
  const SyntheticConfig c = adxlBmi(85);
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  AngleOutput<double> out;
  for (const auto& s : generate(c, {{0, 1.5}, {60, 1.5}, {120, 1.5}, {0, 1}})) out = engine.update(s.imu);
  ASSERT_TRUE(engine.calibrationResult().accepted);
  EXPECT_TRUE(out.status & gyro_axis_used);
  EXPECT_TRUE(out.status & axis_steep);
  EXPECT_LT(axisAngleBetween<double>(engine.axis().v, c.axis) * 180 / pi<double>, 0.5);
  EXPECT_NEAR(out.theta * 180 / pi<double>, 0.0, 0.5);
}

TEST(Engine, GivenHostileSamples_WhenNaNOrTimeGoingBackwards_ThenTheyAreRejectedAndTheStateIsKept) {
  const SyntheticConfig c = adxlBmi();
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}});
  AngleOutput<double> good;
  for (const auto& s : data) good = engine.update(s.imu);
  ImuSample<double> bad = data.back().imu;
  bad.t += 0.001;
  bad.accel.x() = std::numeric_limits<double>::quiet_NaN();
  const AngleOutput<double> rejected = engine.update(bad);
  EXPECT_TRUE(rejected.status & input_rejected);
  EXPECT_EQ(rejected.theta, good.theta);
  ImuSample<double> old = data.front().imu;
  EXPECT_TRUE(engine.update(old).status & input_rejected);
  ImuSample<double> next = data.back().imu;
  next.t += 0.001;
  const AngleOutput<double> after = engine.update(next);
  EXPECT_FALSE(after.status & input_rejected);
  EXPECT_NEAR(after.theta, good.theta, degrees(0.01));
}

TEST(Engine, GivenAGapInTheSamples_WhenTimeJumps_ThenTheGapIsFlaggedAndSigmaGrows) {
  const SyntheticConfig c = adxlBmi();
  AngleEngine<double> engine(paramsFor(EstimatorMode::improved));
  engine.startCalibration();
  auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {90, 1.5}});
  AngleOutput<double> before, at_gap;
  for (std::size_t i = 0; i < data.size(); ++i) {
    ImuSample<double> s = data[i].imu;
    if (i >= data.size() - 700) s.t += 0.5;
    const AngleOutput<double> o = engine.update(s);
    if (i == data.size() - 701) before = o;
    if (i == data.size() - 700) at_gap = o;
  }
  EXPECT_TRUE(at_gap.status & gap);
  EXPECT_GT(at_gap.sigma, 10 * before.sigma);
}

TEST(Engine, GivenSavedState_WhenRestoredIntoAnotherEngine_ThenBothContinueIdentically) {
  const SyntheticConfig c = adxlBmi();
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {10, 1}});
  AngleEngine<double> a(paramsFor(EstimatorMode::improved));
  a.startCalibration();
  const std::size_t half = data.size() / 2 + 1234;
  for (std::size_t i = 0; i < half; ++i) a.update(data[i].imu);
  AngleEngine<double> b(paramsFor(EstimatorMode::improved));
  b.setState(a.state());
  for (std::size_t i = half; i < data.size(); ++i) {
    const auto x = a.update(data[i].imu), y = b.update(data[i].imu);
    ASSERT_EQ(x.theta, y.theta);
    ASSERT_EQ(x.status, y.status);
  }
}

TEST(Engine, GivenAStoredZero_WhenAFreshEngineRestoresItWithTheAxis_ThenTheNextStopReadsTheSameAngle) {
  const SyntheticConfig c = adxlBmi();
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {30, 1.5}, {60, 1.5}});
  AngleEngine<double> before(paramsFor(EstimatorMode::improved));
  before.startCalibration();
  const std::size_t zero_at = data.size() - 1500 - 1875 - 500;  // inside the second stop at 30°
  const std::size_t last_stop = data.size() - 1500;
  AngleOutput<double> out_before;
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (i == zero_at) {
      before.setZero();
      EXPECT_FALSE(before.zeroReference().valid) << "a pending zero is not final";
    }
    out_before = before.update(data[i].imu);
    if (i == zero_at + 100) {
      EXPECT_FALSE(before.zeroReference().valid) << "a zero still being averaged is not final";
    }
  }
  const ZeroReference<double> zero = before.zeroReference();
  ASSERT_TRUE(zero.valid);

  AngleEngine<double> after(paramsFor(EstimatorMode::improved));
  EXPECT_FALSE(after.restoreZero(zero)) << "no axis yet";
  after.setAxis(before.axis());
  ZeroReference<double> broken = zero;
  broken.accel.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(after.restoreZero(broken));
  EXPECT_FALSE(after.restoreZero(ZeroReference<double>{}));
  ASSERT_TRUE(after.restoreZero(zero));
  AngleOutput<double> out_after;
  for (std::size_t i = last_stop; i < data.size(); ++i) out_after = after.update(data[i].imu);
  EXPECT_NEAR(out_after.theta * 180 / pi<double>, 30.0, 0.02);
  EXPECT_NEAR(out_after.theta * 180 / pi<double>, out_before.theta * 180 / pi<double>, 0.01);
  EXPECT_TRUE(out_after.status & zero_set);
}

TEST(Engine, GivenAClockThirtyDaysFromZero_WhenTheOriginIsRebasedEverySecond_ThenFloatMeasuresAsNearZero) {
  const SyntheticConfig c = adxlBmi();
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {10, 1.5}, {45, 1.5}});
  const double start = 30.0 * 86400;  // s
  const AngleEngineParams<float> params;
  AngleEngine<float> near_zero(params), rebased(params), raw(params);
  for (AngleEngine<float>* engine : {&near_zero, &rebased, &raw}) engine->startCalibration();
  double origin = start;  // what the caller keeps exactly (the device: uint64 µs)
  int raw_rejected = 0, hold = 0, static_samples = 0;
  double sum_rebased = 0, sum_near_zero = 0, worst_rebased = 0;
  for (const auto& sample : data) {
    ImuSample<float> imu = testing::cast<float>(sample.imu);
    const AngleOutput<float> reference = near_zero.update(imu);
    imu.t = static_cast<float>(start + sample.imu.t);
    raw_rejected += (raw.update(imu).status & input_rejected) != 0;
    if (start + sample.imu.t - origin >= 2) {
      const double seconds = std::floor(start + sample.imu.t - origin) - 1;
      origin += seconds;
      rebased.rebaseTime(static_cast<float>(seconds));
    }
    imu.t = static_cast<float>(start + sample.imu.t - origin);
    ASSERT_LT(imu.t, 2.0f);
    const AngleOutput<float> out = rebased.update(imu);
    ASSERT_FALSE(out.status & (input_rejected | gap));
    hold = sample.stationary ? hold + 1 : 0;
    if (!(out.status & zero_set) || !(reference.status & zero_set) || hold <= 200) continue;
    const double error = wrapAngle(double(out.theta) - sample.theta) * 180 / pi<double>;
    const double reference_error = wrapAngle(double(reference.theta) - sample.theta) * 180 / pi<double>;
    sum_rebased += error * error;
    sum_near_zero += reference_error * reference_error;
    worst_rebased = std::max(worst_rebased, std::abs(error));
    ++static_samples;
  }
  EXPECT_GT(raw_rejected, static_cast<int>(data.size()) / 2) << "float seconds at 30 days should have failed";
  ASSERT_TRUE(rebased.axisValid());
  ASSERT_GT(static_samples, 2000);
  const double rmse = std::sqrt(sum_rebased / static_samples), reference_rmse = std::sqrt(sum_near_zero / static_samples);
  EXPECT_LT(rmse, 0.015);  // the float bounds of GivenFloatArithmetic...
  EXPECT_LT(worst_rebased, 0.04);
  EXPECT_NEAR(rmse, reference_rmse, 0.003) << "static RMSE " << rmse << " deg vs " << reference_rmse << " near t = 0";
}

}  // namespace
}  // namespace rams::core
