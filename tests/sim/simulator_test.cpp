// The simulator is the ground truth of every accuracy figure: these tests check its physics and statistics
// against independent formulas (Eigen's AngleAxis, textbook rigid-body kinematics, chi-square bounds).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "rams/sim/simulator.hpp"

namespace rams::sim {
namespace {

using Vector = Eigen::Vector3d;

std::vector<SimSample<double>> run(ImuSimulator<double>& simulator, std::size_t limit = 10'000'000) {
  std::vector<SimSample<double>> samples;
  SimSample<double> sample;
  while (samples.size() < limit && simulator.next(sample)) samples.push_back(sample);
  return samples;
}

MotionProfile stops(std::initializer_list<double> angles_deg, double hold = 0.5, double rate_deg = 60) {
  MotionProfile profile;
  for (double angle : angles_deg) profile.add({angle * degree, hold, rate_deg * degree, false});
  return profile;
}

TEST(Simulator, GivenIdealSensorsWhenStationaryThenGravityInBodyIsRotatedInitialReading) {
  Mounting mounting = Mounting::table4(3);
  mounting.axis_elevation = 20 * degree;
  mounting.initial_angle = 35 * degree;
  ImuSimulator<double> simulator(mounting, SensorErrorModel::ideal(), stops({0, 30, -70, 120, 180, -180}), 1);
  const auto samples = run(simulator);
  const Vector v = simulator.axisTrue();
  const Vector g0 = samples.front().imu.accel;
  EXPECT_NEAR(g0.norm(), mounting.gravity, 1e-12);
  EXPECT_NEAR(v.dot(g0), mounting.gravity * std::sin(mounting.axis_elevation), 1e-12);  // elevation of the hinge
  int stationary = 0;
  for (const auto& sample : samples) {
    if (!sample.stationary_true) continue;
    ++stationary;
    const Eigen::Matrix3d rotation = Eigen::AngleAxisd(sample.theta_true, v).toRotationMatrix();
    EXPECT_LT((sample.imu.accel - rotation.transpose() * g0).norm(), 1e-12) << "t=" << sample.imu.t;
    EXPECT_EQ(sample.imu.gyro.norm(), 0.0);
  }
  EXPECT_EQ(stationary, 6 * 500);
}

TEST(Simulator, GivenAxisAgainstSignConventionWhenTurningThenTruthFollowsConvention) {
  Mounting mounting;
  mounting.axis_in_body = {-0.6, 0.8, 0};
  ImuSimulator<double> simulator(mounting, SensorErrorModel::ideal(), stops({0, 40}), 1);
  EXPECT_GE(simulator.axisTrue().x(), 0.0);
  for (const auto& sample : run(simulator)) {
    EXPECT_NEAR(simulator.axisTrue().dot(sample.imu.gyro), sample.rate_true, 1e-12);
  }
  SimSample<double> last;
  ImuSimulator<double> again(mounting, SensorErrorModel::ideal(), stops({0, 40}), 1);
  while (again.next(last)) {
  }
  EXPECT_NEAR(last.theta_true, -40 * degree, 1e-12);  // +40° about the given axis is -40° about the §2.1 axis
}

TEST(Simulator, GivenLeverArmWhenMovingThenTangentialAndCentripetalTermsAppear) {
  Mounting mounting = Mounting::table4(1);
  mounting.lever_arm = {0.1, 0.3, -0.4};
  ImuSimulator<double> simulator(mounting, SensorErrorModel::ideal(), stops({0, 90}, 0.2, 150), 1);
  const auto samples = run(simulator);
  const Vector v = simulator.axisTrue();
  const Vector g0 = samples.front().imu.accel;
  const Vector radial = mounting.lever_arm - mounting.lever_arm.dot(v) * v;  // from the axis to the IMU
  const Vector tangential = v.cross(radial).normalized();
  const double rate_hz = 1000;
  double largest_tangential = 0;
  for (std::size_t k = 1; k + 1 < samples.size(); ++k) {
    const auto& s = samples[k];
    if (s.stationary_true) continue;
    const Vector gravity = Eigen::AngleAxisd(s.theta_true, v).toRotationMatrix().transpose() * g0;
    const Vector kinematic = s.imu.accel - gravity;
    const double angular_acceleration = (samples[k + 1].rate_true - samples[k - 1].rate_true) * rate_hz / 2;
    EXPECT_NEAR(kinematic.dot(v), 0.0, 1e-9);
    EXPECT_NEAR(kinematic.dot(radial.normalized()), -s.rate_true * s.rate_true * radial.norm(), 1e-9);
    EXPECT_NEAR(kinematic.dot(tangential), angular_acceleration * radial.norm(), 2e-3);
    largest_tangential = std::max(largest_tangential, std::abs(kinematic.dot(tangential)));
  }
  EXPECT_GT(largest_tangential, 2.0);  // the move is violent enough for the check to mean something
}

TEST(Simulator, GivenNoiseDensityWhenStationaryThenVarianceMatchesDensity) {
  SensorErrorModel errors;
  errors.accel.noise_density = 50 * micro_g;
  errors.gyro.noise_density = 0.02 * degree;
  const double rate_hz = 800;
  ImuSimulator<double> simulator(Mounting{}, errors, stops({0}, 25.0), 7, rate_hz);
  const auto samples = run(simulator);
  const double n = static_cast<double>(samples.size());
  ASSERT_EQ(samples.size(), 20000u);
  const Vector g0 = simulator.gravityAtZero();
  for (int axis = 0; axis < 3; ++axis) {
    double accel_sum = 0, accel_square = 0, gyro_sum = 0, gyro_square = 0;
    for (const auto& s : samples) {
      const double a = s.imu.accel[axis] - g0[axis];
      const double w = s.imu.gyro[axis];
      accel_sum += a;
      accel_square += a * a;
      gyro_sum += w;
      gyro_square += w * w;
    }
    const double accel_expected = std::pow(errors.accel.noise_density, 2) * rate_hz / 2;
    const double gyro_expected = std::pow(errors.gyro.noise_density, 2) * rate_hz / 2;
    // Sample variance of N normal deviates has relative standard deviation sqrt(2/N) = 1 %: allow 5 sigma.
    EXPECT_NEAR(accel_square / n / accel_expected, 1.0, 0.05) << "accel axis " << axis;
    EXPECT_NEAR(gyro_square / n / gyro_expected, 1.0, 0.05) << "gyro axis " << axis;
    EXPECT_LT(std::abs(accel_sum / n), 5 * std::sqrt(accel_expected / n));
    EXPECT_LT(std::abs(gyro_sum / n), 5 * std::sqrt(gyro_expected / n));
  }
}

TEST(Simulator, GivenBiasRandomWalkWhenStationaryThenBiasSpreadGrowsWithSquareRootOfTime) {
  SensorErrorModel errors;
  errors.gyro.bias_random_walk = 0.014 * degree;
  const double duration = 4.0;
  double sum_square = 0;
  const int runs = 200;
  for (int seed = 0; seed < runs; ++seed) {
    ImuSimulator<double> simulator(Mounting{}, errors, stops({0}, duration), seed, 250);
    run(simulator);
    sum_square += simulator.gyroBias().squaredNorm() / 3;
  }
  const double expected = std::pow(errors.gyro.bias_random_walk, 2) * duration;
  EXPECT_NEAR(sum_square / runs / expected, 1.0, 0.15);  // 600 deviates: relative SD 6 %
}

TEST(Simulator, GivenTable3WhenStationaryThenConstantBiasesHaveTheTableMagnitude) {
  ImuSimulator<double> simulator(Mounting{}, SensorErrorModel::table3(), stops({0}, 2.0), 3);
  const auto samples = run(simulator);
  Vector accel_mean = Vector::Zero(), gyro_mean = Vector::Zero();
  for (const auto& s : samples) {
    accel_mean += s.imu.accel / samples.size();
    gyro_mean += s.imu.gyro / samples.size();
  }
  const Vector accel_bias = accel_mean - simulator.gravityAtZero();
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(std::abs(accel_bias[i]), 50 * milli_g, 0.5 * milli_g);
    EXPECT_NEAR(std::abs(gyro_mean[i]), 0.7 * degree, 0.02 * degree);
  }
  EXPECT_EQ(SensorErrorModel::table3Calibrated().accel.bias, 0.0);
}

TEST(Simulator, GivenAdxl355WhenReadingThenQuantisedAndSaturated) {
  Mounting mounting;
  mounting.lever_arm = {0, 0, 2.0};  // 2 m, 10° at 150°/s: 64 rad/s² peak, beyond the ±8 g range
  const SensorErrorModel errors = SensorErrorModel::adxl355Bmi088();
  ImuSimulator<double> simulator(mounting, errors, stops({0, 10}, 0.1, 150), 5);
  bool saturated = false;
  for (const auto& s : run(simulator)) {
    for (int i = 0; i < 3; ++i) {
      const double steps = s.imu.accel[i] / errors.accel.resolution;
      EXPECT_NEAR(steps, std::round(steps), 1e-6);
      EXPECT_LE(std::abs(s.imu.accel[i]), errors.accel.range);
      saturated = saturated || std::abs(s.imu.accel[i]) > errors.accel.range - errors.accel.resolution;
    }
  }
  EXPECT_TRUE(saturated);
}

TEST(Simulator, GivenSameSeedThenSameStreamAndOtherSeedOtherStream) {
  const MotionProfile profile = stops({0, 20, -20}, 0.3);
  ImuSimulator<double> first(Mounting{}, SensorErrorModel::table3(), profile, 42);
  ImuSimulator<double> second(Mounting{}, SensorErrorModel::table3(), profile, 42);
  ImuSimulator<double> other(Mounting{}, SensorErrorModel::table3(), profile, 43);
  const auto a = run(first), b = run(second), c = run(other);
  ASSERT_EQ(a.size(), b.size());
  ASSERT_EQ(a.size(), c.size());
  int different = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].imu.accel, b[k].imu.accel);
    EXPECT_EQ(a[k].imu.gyro, b[k].imu.gyro);
    EXPECT_EQ(a[k].theta_true, c[k].theta_true);
    different += a[k].imu.accel != c[k].imu.accel;
  }
  EXPECT_EQ(different, static_cast<int>(a.size()));
}

TEST(Simulator, GivenSection5ProfileThenEveryStopHolds1000SamplesAtItsAngle) {
  ImuSimulator<double> simulator(Mounting{}, SensorErrorModel::ideal(), MotionProfile::section5(), 1);
  const auto samples = run(simulator);
  std::vector<int> held(MotionProfile::capacity, 0);
  double peak_rate = 0;
  for (const auto& s : samples) {
    if (s.stationary_true) {
      ++held[s.stop_index];
      EXPECT_EQ(s.rate_true, 0.0);
    }
    peak_rate = std::max(peak_rate, std::abs(s.rate_true));
  }
  const MotionProfile profile = MotionProfile::section5();
  ASSERT_EQ(profile.count, 3u + 1u + 73u);
  for (std::size_t i = 0; i < profile.count; ++i) EXPECT_EQ(held[i], 1000) << "stop " << i;
  EXPECT_NEAR(profile.stops[4].angle, -180 * degree, 1e-12);
  EXPECT_NEAR(profile.stops[profile.count - 1].angle, 180 * degree, 1e-12);
  EXPECT_NEAR(peak_rate, 30 * degree, 0.1 * degree);  // move durations round to whole samples
  EXPECT_EQ(samples.front().phase, Phase::calibrating);
  EXPECT_EQ(samples.back().phase, Phase::measuring);
  // Uniform timestamps at the sample rate.
  for (std::size_t k = 1; k < samples.size(); ++k) EXPECT_NEAR(samples[k].imu.t - samples[k - 1].imu.t, 1e-3, 1e-9);
}

TEST(Simulator, GivenMoveThenDurationFollowsMinimumJerkAndEndsAtTarget) {
  ImuSimulator<double> simulator(Mounting{}, SensorErrorModel::ideal(), stops({0, 10}, 0.2, 30), 1);
  const auto samples = run(simulator);
  int moving = 0;
  for (const auto& s : samples) moving += !s.stationary_true;
  EXPECT_EQ(moving, 625 - 1);  // 1.875 · 10° / (30 °/s) = 0.625 s
  EXPECT_NEAR(samples.back().theta_true, 10 * degree, 1e-15);
}

TEST(Simulator, GivenLoopingProfileThenItNeverEndsAndReturnsToTheStart) {
  MotionProfile profile = stops({0, 20}, 0.1, 100);
  profile.loop = true;
  ImuSimulator<double> simulator(Mounting{}, SensorErrorModel::ideal(), profile, 1);
  const auto samples = run(simulator, 5000);
  ASSERT_EQ(samples.size(), 5000u);
  int returns = 0;
  for (std::size_t k = 1; k < samples.size(); ++k)
    returns += samples[k].stop_index == 0 && samples[k - 1].stop_index == 1;
  EXPECT_GE(returns, 5);
}

TEST(Simulator, GivenFlutterThenOnlyMovingSamplesVibrate) {
  MotionProfile profile = stops({0, 60}, 0.5, 60);
  profile.flutter.amplitude = 0.5;
  profile.flutter.frequency = 35;
  ImuSimulator<double> quiet(Mounting{}, SensorErrorModel::ideal(), stops({0, 60}, 0.5, 60), 1);
  ImuSimulator<double> shaken(Mounting{}, SensorErrorModel::ideal(), profile, 1);
  const auto a = run(quiet), b = run(shaken);
  ASSERT_EQ(a.size(), b.size());
  double largest = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const double difference = (a[k].imu.accel - b[k].imu.accel).norm();
    if (a[k].stationary_true) {
      EXPECT_EQ(difference, 0.0);
    }
    largest = std::max(largest, difference);
  }
  EXPECT_NEAR(largest, 0.5, 0.01);
}

// The continuous tails: rate and angular acceleration are the time derivatives of the angle (central
// differences), the gyro reads the rate about v, and the surface never rests until the profile ends.
void expectConsistentTail(const MotionProfile& profile, double last_stop_deg) {
  Mounting mounting = Mounting::table4(1);
  mounting.lever_arm = {0, 0, 0.3};
  ImuSimulator<double> simulator(mounting, SensorErrorModel::ideal(), profile, 1);
  const auto samples = run(simulator);
  const double dt = 1e-3;
  std::size_t tail_start = 0;
  for (std::size_t k = 0; k < samples.size(); ++k)
    if (samples[k].stationary_true) tail_start = k + 1;
  ASSERT_GT(samples.size() - tail_start, static_cast<std::size_t>(profile.tail.duration * 1000) - 2);
  EXPECT_NEAR(samples[tail_start - 1].theta_true, last_stop_deg * degree, 1e-12);
  double largest = 0;
  for (std::size_t k = tail_start + 1; k + 1 < samples.size(); ++k) {
    const double rate = (samples[k + 1].theta_true - samples[k - 1].theta_true) / (2 * dt);
    const double acceleration = (samples[k + 1].rate_true - samples[k - 1].rate_true) / (2 * dt);
    ASSERT_NEAR(samples[k].rate_true, rate, 1e-3) << k;
    ASSERT_NEAR(samples[k].imu.gyro.dot(simulator.axisTrue()), samples[k].rate_true, 1e-9) << k;
    // What the accelerometer reads beyond gravity and the centripetal term is θ̈ (v × r).
    const Vector v = simulator.axisTrue();
    const Vector gravity = Eigen::AngleAxisd(-samples[k].theta_true, v) * samples.front().imu.accel;
    const Vector tangential = v.cross(mounting.lever_arm);
    const Vector rest = samples[k].imu.accel - gravity -
                        samples[k].rate_true * samples[k].rate_true * v.cross(v.cross(mounting.lever_arm));
    ASSERT_NEAR(rest.dot(tangential) / tangential.squaredNorm(), acceleration, 1e-2) << k;
    EXPECT_FALSE(samples[k].stationary_true);
    largest = std::max(largest, std::abs(samples[k].theta_true - last_stop_deg * degree));
  }
  EXPECT_GT(largest, 10 * degree);
}

TEST(Simulator, GivenChirpTailThenMotionIsSmoothOscillationWithinAmplitude) {
  MotionProfile profile = stops({0, 20}, 0.5, 60);
  profile.tail = {TailKind::chirp, 5.0, 15 * degree, 0.2, 3.0, 1.0, 0};
  expectConsistentTail(profile, 20);
  ImuSimulator<double> simulator(Mounting{}, SensorErrorModel::ideal(), profile, 1);
  const auto samples = run(simulator);
  std::size_t tail_start = 0;
  for (std::size_t k = 0; k < samples.size(); ++k)
    if (samples[k].stationary_true) tail_start = k + 1;
  for (std::size_t k = tail_start; k < samples.size(); ++k)
    ASSERT_LE(std::abs(samples[k].theta_true - 20 * degree), 15.0001 * degree) << k;
}

TEST(Simulator, GivenSwingTailThenReleasedFromRestAndDecaying) {
  MotionProfile profile = stops({0, 60}, 0.5, 60);
  profile.tail = {TailKind::swing, 20.0, 0, 0.5, 0, 0, 10.0};
  expectConsistentTail(profile, 60);
  ImuSimulator<double> simulator(Mounting::table4(1), SensorErrorModel::ideal(), profile, 1);
  const auto samples = run(simulator);
  std::size_t release = 0;
  for (std::size_t k = 0; k < samples.size(); ++k)
    if (samples[k].stationary_true) release = k + 1;
  // From rest: one sample (1 ms) after release the rate is θ̈(0)·1 ms, θ̈(0) = −60°·(ω² + 1/τ²).
  const double w = 2 * 3.14159265358979323846 * 0.5;
  EXPECT_NEAR(samples[release].rate_true, -60 * degree * (w * w + 0.01) * 1e-3, 1e-4);
  // Amplitude e^(-t/τ): over the last 2 s (one swing) the peak is 60°·e^(-18/10) within a few percent.
  double peak = 0;
  for (std::size_t k = samples.size() - 2000; k < samples.size(); ++k)
    peak = std::max(peak, std::abs(samples[k].theta_true));
  EXPECT_NEAR(peak / (60 * degree), std::exp(-18.0 / 10.0), 0.03);
}

TEST(Simulator, GivenFloatScalarThenItFollowsTheDoubleSimulation) {
  const MotionProfile profile = MotionProfile::section7();
  ImuSimulator<double> in_double(Mounting::table4(2), SensorErrorModel::adxl355Bmi088(), profile, 9);
  ImuSimulator<float> in_float(Mounting::table4(2), SensorErrorModel::adxl355Bmi088(), profile, 9);
  SimSample<double> d;
  SimSample<float> f;
  std::size_t count = 0;
  while (in_double.next(d)) {
    ASSERT_TRUE(in_float.next(f));
    EXPECT_NEAR(f.theta_true, d.theta_true, 1e-5);
    EXPECT_LT((f.imu.accel.cast<double>() - d.imu.accel).norm(), 1e-3);
    ++count;
  }
  EXPECT_FALSE(in_float.next(f));
  EXPECT_GT(count, 60'000u);
}

}  // namespace
}  // namespace rams::sim
