// What `ramsctl replay` makes of a rough logger's rows before the engine sees them (ramsctl/replay.hpp:
// repairRecording): held rows and short gaps, against a rate whose truth is known.
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "rams/sim/simulator.hpp"
#include "replay.hpp"

namespace rams::ramsctl {
namespace {

constexpr double pi = 3.14159265358979323846, deg = pi / 180;

// A ±15° oscillation at 3 Hz about z, as the rate a gyro reads (rad/s), logged at 135 Hz.
constexpr double amplitude = 15 * pi / 180, frequency = 3, step = 1.0 / 135;
double trueRate(double t) { return amplitude * 2 * pi * frequency * std::cos(2 * pi * frequency * t); }

// 80 rows of that oscillation, still (gravity along y), none held yet.
std::vector<Sample> oscillationRows() {
  std::vector<Sample> rows;
  for (int k = 0; k < 80; ++k) {
    Sample s;
    s.t = 0.001 + k * step;  // off the grid of the rate's extrema, where two rows would read alike by symmetry
    s.gyro = Eigen::Vector3d(0, 0, trueRate(s.t));
    s.accel = Eigen::Vector3d(0, 9.80665, 0);
    rows.push_back(s);
  }
  return rows;
}

Repaired repairedAtLoggerRate(const std::vector<Sample>& rows) {
  core::AngleEngineParams<double> params;
  params.sensor.sample_rate = 1 / step;
  return repairRecording(rows, params);
}

TEST(Repair, GivenHeldRowsAtTheRatesPeakWhenRepairedThenTheRepeatsFollowTheCurvatureNotAStraightLine) {
  // Rows 45 and 46 repeat row 44's reading (a stale register), at t ≈ 1/3 s, where the rate peaks and bends most.
  std::vector<Sample> rows = oscillationRows();
  for (int k = 45; k <= 46; ++k) rows[k].gyro = rows[44].gyro;
  const Repaired repaired = repairedAtLoggerRate(rows);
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

TEST(Repair, GivenAHeldRunWhoseNextReadingIsHeldTooWhenRepairedThenItsCubicEndsOnTheNextReadingNotOnARepeat) {
  // GIVEN two held runs back to back at the rate's peak: rows 45-46 repeat row 44, rows 48-49 repeat row 47 (row
  // 47 ends the first run and starts the second), row 50 is the next reading
  std::vector<Sample> rows = oscillationRows();
  for (int k = 45; k <= 46; ++k) rows[k].gyro = rows[44].gyro;
  for (int k = 48; k <= 49; ++k) rows[k].gyro = rows[47].gyro;
  // WHEN repaired
  const Repaired repaired = repairedAtLoggerRate(rows);
  ASSERT_EQ(repaired.held_rows, 4u);
  ASSERT_EQ(repaired.samples.size(), rows.size());
  // THEN each run's repeats follow the rate's curvature, the first run's as well as the second's: the slope at
  // row 47 comes from the parabola through rows 44, 47 and 50. Taken through row 48 (47's own value 7 ms later)
  // it is ~0 at the peak's bend, and the first run's repeats leave the rate by ~5 °/s, as far as a straight line
  // (the bench's chirp-rough: 0.11° of angle in one row where a 3 Hz turnaround fell on such runs).
  for (const int first : {44, 47}) {
    double cubic_error = 0, line_error = 0;
    for (int k = first + 1; k <= first + 2; ++k) {
      const double t = rows[k].t;
      cubic_error = std::max(cubic_error, std::abs(repaired.samples[k].gyro.z() - trueRate(t)));
      const double w = (t - rows[first].t) / (rows[first + 3].t - rows[first].t);
      const double line = rows[first].gyro.z() + w * (rows[first + 3].gyro.z() - rows[first].gyro.z());
      line_error = std::max(line_error, std::abs(line - trueRate(t)));
    }
    EXPECT_GT(line_error, 3 * pi / 180) << first;
    EXPECT_LT(cubic_error, 0.1 * line_error) << first << ": " << cubic_error / deg << " °/s vs the line's "
                                             << line_error / deg << " °/s";
  }
}

// The bench's chirp (±15°, 0.2 → 3 Hz, no rest, 0.3 m lever arm, 0.2 m/s² flutter at 35 Hz), 60 s, as a rough
// logger writes it (bench/accuracy: evaluation.hpp, roughen): each row the mean of 6-8 samples of the 1 kHz stream
// (the truth too); `held`: about 2 % of the rows start a run of 2-3 rows that repeat its IMU values. The same random
// draws either way, so both files have the same rows, times and noise.
struct Rows {
  std::vector<Sample> samples;
  std::vector<double> theta_true;  // rad
  std::vector<bool> moving;        // measuring and not at rest
};
Rows roughChirp(uint64_t seed, bool held) {
  sim::MotionProfile profile;
  profile.addCalibration(1.0, 30 * deg);
  profile.add({0, 1.0, 30 * deg, false});
  profile.tail = sim::Tail{sim::TailKind::chirp, 60, 15 * deg, 0.2, 3.0, 1.0, 0};
  profile.flutter.amplitude = 0.2;
  profile.flutter.frequency = 35;
  sim::Mounting mounting = sim::Mounting::table4(1);
  mounting.lever_arm = {0, 0, 0.3};
  sim::ImuSimulator<double> simulator(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, seed);
  Rows rows;
  sim::SimSample<double> s;
  std::mt19937_64 random(seed);
  std::uniform_int_distribution<int> windows(6, 8);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int window = windows(random), repeats = 0;
  double t = 0, theta = 0;
  Eigen::Vector3d accel = Eigen::Vector3d::Zero(), gyro = Eigen::Vector3d::Zero();
  bool moving = true;
  int count = 0;
  while (simulator.next(s)) {
    t += s.imu.t;
    accel += s.imu.accel;
    gyro += s.imu.gyro;
    theta += s.theta_true;
    moving = moving && s.phase == sim::Phase::measuring && !s.stationary_true;
    if (++count < window) continue;
    Sample row;
    row.t = t / window;
    row.accel = accel / window;
    row.gyro = gyro / window;
    if (repeats > 0) {
      if (held) {
        row.accel = rows.samples.back().accel;
        row.gyro = rows.samples.back().gyro;
      }
      --repeats;
    } else if (unit(random) < 0.02) {
      repeats = 2 + static_cast<int>(unit(random) * 2);
    }
    rows.samples.push_back(row);
    rows.theta_true.push_back(theta / window);
    rows.moving.push_back(moving);
    t = theta = 0;
    accel.setZero();
    gyro.setZero();
    moving = true;
    count = 0;
    window = windows(random);
  }
  return rows;
}

// rad, the live angle's RMS error over the moving rows, zero at the first row (in the first stop, where replay puts
// its zero).
double movingRmse(const Rows& rows, const core::AxisEstimate<double>& axis) {
  core::AngleEngineParams<double> params;
  params.sensor.sample_rate = estimateSampleRate(rows.samples);
  std::size_t k = 0, moving = 0;
  double square = 0;
  runWithAxis(rows.samples, params, axis, [&](const Sample&, const core::AngleOutput<double>& out) {
    const std::size_t row = k++;
    if (!rows.moving[row] || !(out.status & core::zero_set) || (out.status & core::awaiting_stop)) return;
    const double error = core::wrapAngle(out.theta - (rows.theta_true[row] - rows.theta_true.front()));
    square += error * error;
    ++moving;
  });
  EXPECT_GT(moving, rows.samples.size() / 2);
  return std::sqrt(square / static_cast<double>(std::max<std::size_t>(moving, 1)));
}

TEST(Repair, GivenHeldRowsInAFastChirpWhenReplayedThenTheFilledInSpecificForceIsNotTakenForAReading) {
  // GIVEN the rough chirp with and without its held rows (same noise, same axis from the intact file's stops)
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const Rows intact = roughChirp(seed, false);
    const Rows held = roughChirp(seed, true);
    core::AngleEngineParams<double> params;
    params.sensor.sample_rate = estimateSampleRate(intact.samples);
    const core::CalibrationResult<double> calibration = calibrateOffline(intact.samples, params);
    ASSERT_TRUE(calibration.accepted);
    // WHEN both are replayed live
    const double with_held = movingRmse(held, calibration.axis), without = movingRmse(intact, calibration.axis);
    // THEN the held rows cost what their guessed rate (on the cubic) costs, 23-31 % here. The repeats' specific force,
    // on a straight line between readings, has neither the lever terms' curvature nor the flutter the sensor saw:
    // taken as a reading by the moving update it costs 45-83 % (seeds 1-3; bench chirp-rough: 0.023° → 0.032°).
    EXPECT_LT(with_held, 1.4 * without) << seed << ": " << with_held / deg << "° vs " << without / deg << "°";
  }
}

}  // namespace
}  // namespace rams::ramsctl
