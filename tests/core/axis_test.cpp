// Axis from stationary gravity (eq. 23, plane fit), the gravity-circle centre, the gyro axis and the calibration
// decision with its rejection reasons.
#include <cstring>
#include <random>

#include <gtest/gtest.h>

#include "rams/core/calibration.hpp"
#include "synthetic_imu.hpp"

namespace rams::core {
namespace {

using testing::SyntheticConfig;

constexpr double adxl_sigma = 22.5e-6 * 9.80665 * 22.3606798;  // per sample at 1 kHz, m/s²

Positions<double> stopsAt(const SyntheticConfig& c, std::initializer_list<double> angles_deg, double samples = 1000,
                          unsigned seed = 3) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0, 1);
  Positions<double> set;
  const Vector3<double> a0 = testing::zeroGravity(c);
  for (double deg : angles_deg) {
    PositionMean<double> p;
    p.samples = samples;
    const double sigma = c.accel_sigma / std::sqrt(samples);
    p.accel = rotateBack<double>(degrees(deg), c.axis, a0) + c.accel_bias +
              sigma * Vector3<double>(normal(rng), normal(rng), normal(rng));
    set.add(p);
  }
  return set;
}

double degreesBetween(const Vector3<double>& a, const Vector3<double>& b) {
  return axisAngleBetween<double>(a, b) * 180 / pi<double>;
}

TEST(AxisFromPositions, GivenThreeExactPositions_WhenUsingEq23AndThePlaneFit_ThenBothReturnTheAxisWithItsSign) {
  SyntheticConfig c;
  c.axis = Vector3<double>(-0.8070, 0.5864, -0.0698).normalized();  // Table 4, test 3, with the wrong sign
  const Positions<double> set = stopsAt(c, {0, 25, 70});
  const Vector3<double> expected = canonicalAxis<double>(c.axis);
  const Vector3<double> eq23 = axisFromThreePositions<double>(set.items[0].accel, set.items[1].accel, set.items[2].accel);
  EXPECT_LT((eq23 - expected).norm(), 1e-12);
  const PlaneFit<double> plane = fitPlane(set, 0.01);
  ASSERT_TRUE(plane.valid);
  EXPECT_LT((plane.normal - expected).norm(), 1e-9);
  EXPECT_GT(plane.normal.x(), 0.0);
  EXPECT_NEAR(plane.residual_rms, 0.0, 1e-6);
}

TEST(AxisFromPositions, GivenManyNoisyPositions_WhenPlaneFitted_ThenErrorIsSmallAndMatchesPredictedSigma) {
  SyntheticConfig c;
  c.accel_sigma = 50e-6 * 9.80665 * 22.36;
  double worst = 0, predicted = 0;
  for (unsigned seed = 1; seed <= 20; ++seed) {
    const Positions<double> set = stopsAt(c, {0, 30, 60, -40, 120, -150}, 1000, seed);
    const PlaneFit<double> plane = fitPlane(set, c.accel_sigma);
    worst = std::max(worst, degreesBetween(plane.normal, c.axis));
    predicted = plane.axis_sigma * 180 / pi<double>;
  }
  EXPECT_LT(worst, 0.01);
  EXPECT_GT(predicted, worst / 5);  // the prediction is of the right order
  EXPECT_LT(predicted, worst * 5 + 1e-4);
}

TEST(GravityCircle, GivenA50mgAccelBiasAndSpreadStops_WhenCentreFitted_ThenTheInPlaneBiasIsRecovered) {
  SyntheticConfig c;
  c.accel_sigma = 50e-6 * 9.80665 * 22.36;
  c.accel_bias = Vector3<double>(0.35, -0.30, 0.15) * 9.80665 / 10;  // |b| ≈ 48 mg
  const Positions<double> set = stopsAt(c, {0, 30, 60, 120, 180, -120, -60});
  const CircleFit<double> fit = fitCircleCentre(set, c.axis, c.accel_sigma, 1.0);
  ASSERT_TRUE(fit.valid);
  const Vector3<double> expected_in_plane = perpendicularPart<double>(c.accel_bias, c.axis);
  const Vector3<double> got_in_plane = perpendicularPart<double>(fit.centre, c.axis);
  EXPECT_LT((got_in_plane - expected_in_plane).norm(), 0.5e-3 * 9.80665);  // within 0.5 mg
  EXPECT_LT(fit.centre_sigma, 0.2e-3 * 9.80665);
  EXPECT_NEAR(fit.radius, 9.80665, 0.05);
}

TEST(GravityCircle, GivenClusteredStops_WhenCentreFitted_ThenThePriorHoldsTheUnobservableDirection) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  const Positions<double> set = stopsAt(c, {0, 3, 6});  // no bias: the true centre is on the axis line
  const CircleFit<double> fit = fitCircleCentre(set, c.axis, c.accel_sigma, 0.5);
  ASSERT_TRUE(fit.valid);
  EXPECT_LT(perpendicularPart<double>(fit.centre, c.axis).norm(), 0.5);  // not flung off by the noise
  EXPECT_GT(fit.centre_sigma, 0.05);                                      // and it says it is uncertain
}

TEST(GyroAxis, GivenRatesAlongAnAxisWithNoise_WhenAccumulated_ThenThePrincipalDirectionIsTheAxis) {
  SyntheticConfig c;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0, 1);
  GyroAxisAccumulator<double> acc;
  for (int i = 0; i < 2000; ++i) {
    const double speed = degrees(30.0) * std::sin(i * 0.003);
    acc.add(speed * c.axis + 0.0077 * Vector3<double>(normal(rng), normal(rng), normal(rng)), 0.001, degrees(2.0));
  }
  EXPECT_GT(acc.rotation(), degrees(10.0));
  EXPECT_LT(degreesBetween(acc.axis(), c.axis), 0.1);
  EXPECT_GE(acc.axis().x(), 0.0);
}

struct CalibrationCase {
  Positions<double> positions;
  GyroAxisAccumulator<double> gyro;
  CalibrationParams<double> params;
  int short_segments = 0;
  CalibrationResult<double> run() const {
    return evaluateCalibration(positions, gyro, params, adxl_sigma, short_segments, false);
  }
};

GyroAxisAccumulator<double> gyroAbout(const Vector3<double>& axis, double total_deg) {
  GyroAxisAccumulator<double> g;
  for (int i = 0; i < 1000; ++i) g.add(degrees(total_deg) * axis, 0.001, degrees(2.0));
  return g;
}

TEST(Calibration, GivenThreeGoodStops_WhenEvaluated_ThenAcceptedWithQualityFigures) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  CalibrationCase k{stopsAt(c, {0, 30, 60}), gyroAbout(c.axis, 60), {}};
  const auto r = k.run();
  ASSERT_TRUE(r.accepted) << describe(r.reason);
  EXPECT_LT(degreesBetween(r.axis.v, c.axis), 0.05);
  EXPECT_NEAR(r.axis.spread, degrees(60.0), degrees(0.1));
  EXPECT_NEAR(r.axis.elevation, 0.0, degrees(0.1));
  EXPECT_EQ(r.axis.positions_used, 3);
  EXPECT_GE(r.axis.gyro_axis_angle, 0.0);
  EXPECT_LT(r.axis.gyro_axis_angle, degrees(0.1));
}

TEST(Calibration, GivenStopsTwoDegreesApart_WhenEvaluated_ThenRejectedAsTooCloseSayingHowFarApart) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  CalibrationCase k{stopsAt(c, {0, 2, 4}), {}, {}};
  const auto r = k.run();
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, CalibrationRejection::positions_too_close);
  EXPECT_NE(std::strstr(describe(r.reason), "10 degrees"), nullptr);
  EXPECT_NEAR(r.required_separation, degrees(10.0), 1e-12);
}

TEST(Calibration, GivenOnlyShortStops_WhenFinished_ThenRejectedForTooFewStationarySamples) {
  SyntheticConfig c;
  CalibrationCase k{stopsAt(c, {0, 30}), {}, {}};
  k.short_segments = 4;
  EXPECT_EQ(k.run().reason, CalibrationRejection::too_few_stationary_samples);
  k.short_segments = 0;
  EXPECT_EQ(k.run().reason, CalibrationRejection::too_few_positions);
}

TEST(Calibration, GivenAnAxis85DegreesAboveHorizontal_WhenNoGyroFallback_ThenRejectedAsTooSteep) {
  SyntheticConfig c;
  c.elevation_deg = 85;
  CalibrationCase k{stopsAt(c, {0, 60, 120}), {}, {}};
  k.params.gyro_fallback = false;
  const auto r = k.run();
  EXPECT_FALSE(r.accepted);
  EXPECT_EQ(r.reason, CalibrationRejection::axis_too_steep);
  EXPECT_NE(std::strstr(describe(r.reason), "60 degrees"), nullptr);
}

TEST(Calibration, GivenASteepAxisAndMotionSeenByTheGyro_WhenEvaluated_ThenTheGyroAxisIsUsedWithAWarning) {
  SyntheticConfig c;
  c.elevation_deg = 85;
  CalibrationCase k{stopsAt(c, {0, 60, 120}), gyroAbout(c.axis, 120), {}};
  const auto r = k.run();
  ASSERT_TRUE(r.accepted);
  EXPECT_TRUE(r.axis.from_gyro);
  EXPECT_TRUE(r.warnings & warning_gyro_axis_used);
  EXPECT_TRUE(r.warnings & warning_axis_steep);
  EXPECT_LT(degreesBetween(r.axis.v, c.axis), 0.01);
}

TEST(Calibration, GivenAllStopsAtOnePosition_WhenTheGyroSawTheMoves_ThenTheGyroAxisIsTheFallback) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  CalibrationCase k{stopsAt(c, {0, 0.1, 0.2}), gyroAbout(c.axis, 40), {}};
  const auto r = k.run();
  ASSERT_TRUE(r.accepted);
  EXPECT_TRUE(r.axis.from_gyro);
  k.params.gyro_fallback = false;
  EXPECT_EQ(k.run().reason, CalibrationRejection::positions_too_close);
}

TEST(Calibration, GivenAStopOffThePlane_WhenEvaluated_ThenRejectedAsInconsistent) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  CalibrationCase k{stopsAt(c, {0, 30, 60, 90}), {}, {}};
  k.positions.items[3].accel += 0.3 * c.axis;  // the sensor slipped before the fourth stop
  EXPECT_EQ(k.run().reason, CalibrationRejection::inconsistent_positions);
}

TEST(Calibration, GivenAGyroAxisFiveDegreesOff_WhenEvaluated_ThenRejectedBecauseTheGyroDisagrees) {
  SyntheticConfig c;
  c.accel_sigma = adxl_sigma;
  const Vector3<double> off = rotationMatrix<double>(degrees(5.0), Vector3<double>::UnitZ()) * c.axis;
  CalibrationCase k{stopsAt(c, {0, 30, 60}), gyroAbout(off, 60), {}};
  const auto r = k.run();
  EXPECT_EQ(r.reason, CalibrationRejection::gyro_disagrees);
  EXPECT_NEAR(r.axis.gyro_axis_angle, degrees(5.0), degrees(0.5));
}

TEST(Calibration, EveryReasonHasASentence) {
  for (int i = 0; i <= static_cast<int>(CalibrationRejection::not_finished); ++i)
    EXPECT_GT(std::strlen(describe(static_cast<CalibrationRejection>(i))), 10u) << i;
}

}  // namespace
}  // namespace rams::core
