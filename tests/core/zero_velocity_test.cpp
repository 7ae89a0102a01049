// Zero-velocity detection on synthetic segments: the paper's detector (Table 1) and the robust one.
#include <gtest/gtest.h>

#include "rams/core/zero_velocity.hpp"
#include "synthetic_imu.hpp"

namespace rams::core {
namespace {

using testing::generate;
using testing::Stop;
using testing::SyntheticConfig;

struct Agreement {
  double stops_detected;   // fraction of truly stationary samples (0.15 s or more into a stop) flagged stationary
  double moves_flagged;    // fraction of moving samples faster than 2°/s flagged stationary
};

template <class Detector> Agreement score(Detector& zvd, const std::vector<testing::SyntheticSample>& data) {
  int hold = 0, stops = 0, stops_hit = 0, moves = 0, moves_hit = 0;
  double previous = 0;
  for (const auto& s : data) {
    const bool flagged = zvd.update(s.imu);
    hold = s.stationary ? hold + 1 : 0;
    const double rate = std::abs(s.theta - previous) * 1000;
    previous = s.theta;
    if (s.stationary && hold > 150) {
      ++stops;
      stops_hit += flagged;
    }
    if (!s.stationary && rate > degrees(2.0)) {
      ++moves;
      moves_hit += flagged;
    }
  }
  return {stops ? double(stops_hit) / stops : 0, moves ? double(moves_hit) / moves : 0};
}

const std::vector<Stop> stops = {{0, 1}, {20, 1}, {-30, 1}, {90, 1}, {-150, 1}, {170, 1}};

SyntheticConfig table3(bool calibrated) {
  SyntheticConfig c;
  c.accel_sigma = 50e-6 * 9.80665 * 22.36;
  c.gyro_sigma = degrees(0.02) * 22.36;
  c.gyro_bias = Vector3<double>(degrees(0.7), degrees(-0.2), degrees(0.1));
  if (!calibrated) c.accel_bias = Vector3<double>(0.3, -0.35, 0.1);  // ≈ 48 mg
  return c;
}

TEST(PaperZvd, GivenACalibratedAccelerometer_WhenStopsAndMovesAlternate_ThenStopsAreFoundAndMovesAreNot) {
  PaperZeroVelocityDetector<double> zvd;
  const Agreement a = score(zvd, generate(table3(true), stops));
  EXPECT_GT(a.stops_detected, 0.95);
  EXPECT_LT(a.moves_flagged, 0.05);
}

TEST(PaperZvd, GivenTable1Exactly_WhenTheSensorTurnsOnTheAxis_ThenMovesLookStationary) {
  // Documents why the §3.1 gyro condition is on by default: |a| stays at g during a pure rotation.
  PaperZvdParams<double> p;
  p.gyro_threshold = 0;
  PaperZeroVelocityDetector<double> zvd(p);
  EXPECT_GT(score(zvd, generate(table3(true), stops)).moves_flagged, 0.5);
}

TEST(PaperZvd, GivenA50mgAccelBias_WhenStationary_ThenTheMagnitudeBandFailsButTheRobustDetectorWorks) {
  const auto data = generate(table3(false), stops);
  PaperZeroVelocityDetector<double> paper;
  RobustZeroVelocityDetector<double> robust;
  const Agreement p = score(paper, data);
  const Agreement r = score(robust, data);
  EXPECT_LT(p.stops_detected, 0.5);
  EXPECT_GT(r.stops_detected, 0.95);
  EXPECT_LT(r.moves_flagged, 0.02);
}

TEST(RobustZvd, GivenAGyroBias_WhenStationaryLongEnough_ThenItIsLearnedAndSlowTurnsAreMotion) {
  SyntheticConfig c = table3(false);
  c.peak_rate_deg = 4;  // slow turntable moves
  const auto data = generate(c, {{0, 2}, {10, 2}, {0, 2}});
  RobustZeroVelocityDetector<double> zvd;
  const Agreement a = score(zvd, data);
  ASSERT_TRUE(zvd.biasLearned());
  EXPECT_LT((zvd.gyroBias() - c.gyro_bias).norm(), degrees(0.05));
  EXPECT_GT(a.stops_detected, 0.95);
  EXPECT_LT(a.moves_flagged, 0.02);
}

TEST(RobustZvd, GivenAKnock_WhenTheAccelerometerShakes_ThenTheStopIsInterrupted) {
  SyntheticConfig c = table3(true);
  auto data = generate(c, {{0, 2}});
  RobustZeroVelocityDetector<double> zvd;
  bool during_knock = true;
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (i >= 1500 && i < 1530) data[i].imu.accel.x() += (i % 2 ? 0.5 : -0.5);
    const bool flagged = zvd.update(data[i].imu);
    if (i >= 1510 && i < 1530) during_knock = during_knock && !flagged;
  }
  EXPECT_TRUE(during_knock);
}

}  // namespace
}  // namespace rams::core
