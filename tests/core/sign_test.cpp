// One sign per surface: the default sign of a new axis does not depend on noise for any axis direction (a
// component rule like §2.1's v_x >= 0 does, near v_x = 0), refits never flip it, and a step in the reading
// while stationary is flagged.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "rams/core/angle_engine.hpp"
#include "synthetic_imu.hpp"

namespace rams::core {
namespace {

using testing::generate;
using testing::Stop;
using testing::SyntheticConfig;
using testing::SyntheticSample;

constexpr double kRadToDeg = 180 / pi<double>;

SyntheticConfig noisyHinge(const Vector3<double>& axis, unsigned seed) {
  SyntheticConfig c;
  c.axis = axis.normalized();
  c.accel_sigma = 22.5e-6 * 9.80665 * 22.36;
  c.gyro_sigma = degrees(0.014) * 22.36;
  c.gyro_bias = Vector3<double>(degrees(0.3), degrees(-0.2), degrees(0.25));
  c.seed = seed;
  return c;
}

// Axes at and next to v_x = 0, where §2.1's rule picks the sign by noise.
std::vector<Vector3<double>> axesNearVxZero() {
  std::vector<Vector3<double>> axes;
  for (const double vx : {0.0, 1e-6, -1e-6, 1e-3, -1e-3}) axes.emplace_back(vx, 0.70710678, 0.70710678);  // the rudder
  return axes;
}

// Calibration stops (first move positive), then measuring stops on both sides of the zero.
const std::vector<Stop> kProtocol = {{0, 1.5}, {30, 1.5}, {60, 1.5}, {0, 1.0}, {-40, 1.0}, {20, 1.0}, {70, 1.0}, {-10, 1.0}};

// Largest error at the ends of the stops, after the axis is found (deg); -1 if there never was an axis.
double worstStopError(AngleEngine<double>& engine, const std::vector<SyntheticSample>& data) {
  double worst = -1;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const AngleOutput<double> out = engine.update(data[i].imu);
    const bool stop_ends = data[i].stationary && (i + 1 == data.size() || !data[i + 1].stationary);
    if (stop_ends && (out.status & axis_valid) && !(out.status & awaiting_stop))
      worst = std::max(worst, std::abs(wrapAngle(out.theta - data[i].theta)) * kRadToDeg);
  }
  return worst;
}

TEST(Sign, GivenAxesAtVxZero_WhenCalibratedOnlineWithTenSeeds_ThenTheAngleHasTheSignOfTheFirstMoveInEverySeed) {
  for (const auto& axis : axesNearVxZero()) {
    for (unsigned seed = 1; seed <= 10; ++seed) {
      AngleEngine<double> engine;
      engine.startCalibration();
      const double worst = worstStopError(engine, generate(noisyHinge(axis, seed), kProtocol));
      ASSERT_TRUE(engine.calibrationResult().accepted) << axis.transpose() << " seed " << seed;
      // -theta would be 20..80 degrees off at the stops.
      EXPECT_GE(worst, 0) << axis.transpose() << " seed " << seed << ": no angle";
      EXPECT_LT(worst, 0.1) << axis.transpose() << " seed " << seed << ": the sign or the angle is wrong";
    }
  }
}

TEST(Sign, GivenAxesAtVxZero_WhenCalibratedOfflineOnAWholeRecording_ThenEverySeedGivesTheSameSign) {
  for (const auto& axis : axesNearVxZero()) {
    for (unsigned seed = 1; seed <= 10; ++seed) {
      const auto data = generate(noisyHinge(axis, seed), kProtocol);
      // As ramsctl replay does it: every stop of the file in one calibration, then a second pass.
      AngleEngineParams<double> params;
      params.calibration.positions_needed = 0;
      AngleEngine<double> first(params);
      first.startCalibration();
      for (const auto& s : data) first.update(s.imu);
      const CalibrationResult<double> result = first.finishCalibration();
      ASSERT_TRUE(result.accepted) << axis.transpose() << " seed " << seed;
      EXPECT_GT(result.axis.v.dot(axis.normalized()), 0.999) << axis.transpose() << " seed " << seed;
      AngleEngine<double> second(params);
      second.setAxis(result.axis);
      const double worst = worstStopError(second, data);
      EXPECT_GE(worst, 0);
      EXPECT_LT(worst, 0.1) << axis.transpose() << " seed " << seed;
    }
  }
}

TEST(Sign, GivenAnAxisAtVxZero_WhenAThousandStopsRefitIt_ThenItNeverFlipsAndEveryStopReadsTrue) {
  const Vector3<double> truth = Vector3<double>(0, 1, 1).normalized();
  SyntheticConfig c = noisyHinge(truth, 7);
  c.peak_rate_deg = 120;
  std::vector<Stop> stops = {{0, 1.0}};
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(-80, 80);
  for (int i = 0; i < 1000; ++i) stops.push_back({angle(rng), 0.6});
  const auto data = generate(c, stops);
  AngleEngine<double> engine;
  AxisEstimate<double> given;
  given.v = Vector3<double>(1e-3, 1, 1).normalized();  // 0.04° off, and v_x > 0 where the truth has 0
  given.axis_sigma = degrees(0.5);                      // so that the refits replace it
  engine.setAxis(given);
  Vector3<double> previous = engine.axis().v;
  int refits = 0, stops_checked = 0;
  double worst = 0;
  for (std::size_t i = 0; i < data.size(); ++i) {
    const AngleOutput<double> out = engine.update(data[i].imu);
    if (engine.axis().v != previous) {
      ++refits;
      ASSERT_GT(engine.axis().v.dot(previous), 0.99) << "refit " << refits << " flipped the axis";
      previous = engine.axis().v;
    }
    const bool stop_ends = data[i].stationary && (i + 1 == data.size() || !data[i + 1].stationary);
    if (stop_ends && !(out.status & awaiting_stop)) {
      worst = std::max(worst, std::abs(wrapAngle(out.theta - data[i].theta)) * kRadToDeg);
      ++stops_checked;
    }
    EXPECT_FALSE(out.status & step_detected) << "sample " << i;
  }
  EXPECT_GE(stops_checked, 999);
  EXPECT_GE(refits, 20) << "too few refits were adopted to show anything";
  EXPECT_GT(engine.axis().v.dot(truth), 0.9999);
  EXPECT_LT(worst, 0.1);
}

TEST(Step, GivenAStationarySurface_WhenTheAngleJumpsWithoutCause_ThenTheSampleIsFlaggedAndCounted) {
  const SyntheticConfig c = noisyHinge(Vector3<double>(0.1734, 0.9835, -0.0523), 3);
  const auto data = generate(c, {{0, 1.5}, {30, 1.5}, {60, 1.5}, {0, 1.0}, {20, 4.0}});
  AngleEngine<double> engine;
  engine.startCalibration();
  std::size_t i = 0;
  for (; i < data.size() - 1000; ++i) ASSERT_FALSE(engine.update(data[i].imu).status & step_detected) << i;
  ASSERT_TRUE(engine.state().output.stationary);
  EXPECT_EQ(engine.steps(), 0u);
  // A corrupted state (as a wrong update or a sign flip would leave it): θ 1° off, nothing to explain it.
  AngleEngineState<double> corrupted = engine.state();
  corrupted.ekf.shiftTheta(degrees(1.0));
  engine.setState(corrupted);
  const AngleOutput<double> out = engine.update(data[i].imu);
  EXPECT_TRUE(out.status & step_detected);
  EXPECT_EQ(engine.steps(), 1u);
  // The sample's own accelerometer update already pulls θ back a little (its gain is about 1 %).
  EXPECT_NEAR(engine.lastStep(), degrees(1.0), degrees(0.05));
  // A zero taken here is a cause: no step.
  engine.setZero();
  for (int k = 0; k < 5; ++k) EXPECT_FALSE(engine.update(data[++i].imu).status & step_detected);
}

}  // namespace
}  // namespace rams::core
