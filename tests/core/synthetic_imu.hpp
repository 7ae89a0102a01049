// A small synthetic IMU-on-a-hinge generator for the core unit tests (the full simulator lives in device/sim).
// Turntable-like: the sensor sits on the axis (no lever arm), min-jerk moves between stops.
#pragma once

#include <cmath>
#include <random>
#include <vector>

#include "rams/core/rotation.hpp"

namespace rams::core::testing {

struct Stop {
  double angle_deg;  // where to stop
  double hold_s;     // how long to stay
};

struct SyntheticConfig {
  Vector3<double> axis = Vector3<double>(0.1734, 0.9835, -0.0523).normalized();  // §5 axis
  double elevation_deg = 0.0;     // axis elevation above horizontal
  double gravity = 9.80665;       // m/s²
  double rate = 1000.0;           // Hz
  double peak_rate_deg = 30.0;    // °/s, peak of each min-jerk move
  double accel_sigma = 0.0;       // m/s², per-sample white noise (density * sqrt(rate / 2))
  double gyro_sigma = 0.0;        // rad/s, per-sample white noise
  Vector3<double> accel_bias = Vector3<double>::Zero();  // m/s²
  Vector3<double> gyro_bias = Vector3<double>::Zero();   // rad/s
  unsigned seed = 1;
};

struct SyntheticSample {
  ImuSample<double> imu;
  double theta;     // rad, truth (0 at the first stop)
  bool stationary;  // truth
};

// Gravity reading at theta = 0 for an axis at the configured elevation.
inline Vector3<double> zeroGravity(const SyntheticConfig& c) {
  Vector3<double> e1, e2;
  planeBasis<double>(c.axis, e1, e2);
  const double g = degrees(c.elevation_deg);
  return c.gravity * (std::sin(g) * c.axis + std::cos(g) * (0.6 * e1 + 0.8 * e2));
}

inline std::vector<SyntheticSample> generate(const SyntheticConfig& c, const std::vector<Stop>& stops) {
  std::vector<SyntheticSample> out;
  std::mt19937_64 rng(c.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  const Vector3<double> a0 = zeroGravity(c);
  const double dt = 1.0 / c.rate;
  double t = 0.0;
  const auto emit = [&](double theta, double omega, bool stationary) {
    SyntheticSample s;
    s.imu.t = t;
    s.imu.accel = rotateBack<double>(theta, c.axis, a0) + c.accel_bias +
                  c.accel_sigma * Vector3<double>(normal(rng), normal(rng), normal(rng));
    s.imu.gyro = omega * c.axis + c.gyro_bias + c.gyro_sigma * Vector3<double>(normal(rng), normal(rng), normal(rng));
    s.theta = theta;
    s.stationary = stationary;
    out.push_back(s);
    t += dt;
  };
  double current = degrees(stops.empty() ? 0.0 : stops.front().angle_deg);
  const double origin = current;
  for (const Stop& stop : stops) {
    const double target = degrees(stop.angle_deg);
    const double delta = target - current;
    if (std::abs(delta) > 0) {
      const double duration = 1.875 * std::abs(delta) / degrees(c.peak_rate_deg);
      const int n = static_cast<int>(std::ceil(duration / dt));
      for (int i = 0; i < n; ++i) {
        const double tau = (i + 1) * dt / duration;
        const double u = std::min(tau, 1.0);
        const double shape = u * u * u * (10 - 15 * u + 6 * u * u);
        const double speed = 30 * u * u * (1 - u) * (1 - u) / duration;
        emit(current + delta * shape - origin, delta * speed, false);
      }
    }
    current = target;
    const int hold = static_cast<int>(std::lround(stop.hold_s * c.rate));
    for (int i = 0; i < hold; ++i) emit(current - origin, 0.0, true);
  }
  return out;
}

// Section 7 style: three calibration stops, then -180..180 every `step_deg` with `hold_s` pauses.
inline std::vector<Stop> sweep(double step_deg, double hold_s, bool with_calibration = true) {
  std::vector<Stop> stops;
  if (with_calibration) stops = {{0, 1.5}, {30, 1.5}, {60, 1.5}, {0, 1.5}};
  for (double a = -180; a <= 180.0 + 1e-9; a += step_deg) stops.push_back({a, hold_s});
  return stops;
}

template <class S> ImuSample<S> cast(const ImuSample<double>& s) {
  ImuSample<S> r;
  r.t = static_cast<S>(s.t);
  r.accel = s.accel.cast<S>();
  r.gyro = s.gyro.cast<S>();
  return r;
}

}  // namespace rams::core::testing
