// What `ramsctl replay` makes of a rough logger's rows before the engine sees them (ramsctl/replay.hpp:
// repairRecording): held rows and short gaps, against a rate whose truth is known.
#include <cmath>
#include <vector>

#include <gtest/gtest.h>

#include "replay.hpp"

namespace rams::ramsctl {
namespace {

constexpr double pi = 3.14159265358979323846;

// A ±15° oscillation at 3 Hz about z, as the rate a gyro reads (rad/s), logged at 135 Hz.
constexpr double amplitude = 15 * pi / 180, frequency = 3, step = 1.0 / 135;
double trueRate(double t) { return amplitude * 2 * pi * frequency * std::cos(2 * pi * frequency * t); }

TEST(Repair, GivenHeldRowsAtTheRatesPeakWhenRepairedThenTheRepeatsFollowTheCurvatureNotAStraightLine) {
  // Rows 45 and 46 repeat row 44's reading (a stale register), at t ≈ 1/3 s, where the rate peaks and bends most.
  std::vector<Sample> rows;
  for (int k = 0; k < 80; ++k) {
    Sample s;
    s.t = 0.001 + k * step;  // off the grid of the rate's extrema, where two rows would read alike by symmetry
    s.gyro = Eigen::Vector3d(0, 0, trueRate(s.t));
    s.accel = Eigen::Vector3d(0, 9.80665, 0);
    rows.push_back(s);
  }
  for (int k = 45; k <= 46; ++k) rows[k].gyro = rows[44].gyro;
  core::AngleEngineParams<double> params;
  params.sensor.sample_rate = 1 / step;
  const Repaired repaired = repairRecording(rows, params);
  ASSERT_EQ(repaired.held_rows, 2u);
  ASSERT_EQ(repaired.samples.size(), rows.size());
  double cubic_error = 0, line_error = 0;
  for (int k = 45; k <= 46; ++k) {
    const double t = rows[k].t;
    cubic_error = std::max(cubic_error, std::abs(repaired.samples[k].gyro.z() - trueRate(t)));
    const double w = (t - rows[44].t) / (rows[47].t - rows[44].t);
    const double line = rows[44].gyro.z() + w * (rows[47].gyro.z() - rows[44].gyro.z());
    line_error = std::max(line_error, std::abs(line - trueRate(t)));
  }
  // A straight line cuts the peak by ~5 °/s here (0.1° of angle over the run); the cubic keeps it within a
  // tenth of that.
  EXPECT_GT(line_error, 3 * pi / 180);
  EXPECT_LT(cubic_error, 0.1 * line_error);
}

}  // namespace
}  // namespace rams::ramsctl
