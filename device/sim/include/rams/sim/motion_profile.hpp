#pragma once
// Motion of the hinged surface: a fixed-capacity list of stops visited in order, with smooth
// minimum-jerk moves between them so that angle, rate and angular acceleration are exact at every sample.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

#include "rams/sim/sensor_error_model.hpp"

namespace rams::sim {

struct Stop {
  double angle = 0;         // rad, surface angle about the hinge, relative to the profile's θ = 0
  double hold = 1;          // s, time spent stationary at this stop
  double rate = 30 * degree;  // rad/s, peak rate of the move INTO this stop (minimum jerk: duration = 1.875·|Δθ|/rate)
  bool calibration = false;   // the stop (and the move into it) belongs to the calibration phase
};

// Structural vibration while the surface moves: a translational acceleration of the hinge.
struct Flutter {
  double amplitude = 0;   // m/s², peak acceleration; 0 = no flutter
  double frequency = 0;   // Hz
  Eigen::Vector3d direction_in_body = Eigen::Vector3d::Zero();  // direction in B; zero = perpendicular to the axis
};

// Continuous motion after the last stop's hold, with no rest (the profile then ends):
//   chirp: θ = θ_last + A·e(t)·sin φ(t), φ = 2π(f₀t + (f₁−f₀)t²/(2T)), e a minimum-jerk ramp 0 → 1 over
//          `ramp` seconds so that the rate starts from zero;
//   swing: a damped pendulum about θ = 0 released from rest at θ_last: θ = θ_last·e^(−t/τ)(cos ωt + sin ωt/(ωτ)),
//          ω = 2π·f₀ (the exact solution of θ̈ + 2θ̇/τ + (ω² + 1/τ²)θ = 0 with θ̇(0) = 0).
// Angle, rate and angular acceleration are analytic, as for the moves.
enum class TailKind : uint8_t { none, chirp, swing };
struct Tail {
  TailKind kind = TailKind::none;
  double duration = 0;    // s
  double amplitude = 0;   // rad, chirp amplitude A (swing: the release angle is the last stop's angle)
  double f0 = 0, f1 = 0;  // Hz, chirp start and end frequency (swing: f0 is the swing frequency)
  double ramp = 1;        // s, chirp envelope ramp
  double decay = 30;      // s, swing amplitude time constant τ
};

struct MotionProfile {
  static constexpr std::size_t capacity = 160;
  Stop stops[capacity]{};
  std::size_t count = 0;
  bool loop = false;   // after the last stop move back to the first and repeat forever
  Flutter flutter{};
  Tail tail{};  // continuous motion after the last stop (not with loop)

  // Appends a stop; false (and nothing changed) when the profile is full.
  bool add(const Stop& stop) {
    if (count >= capacity) return false;
    stops[count++] = stop;
    return true;
  }

  // Three calibration positions (0°, +45°, -45°, each held calibration_hold seconds, then back to 0°): the
  // "three rotations" of the paper's §7 protocol.
  void addCalibration(double calibration_hold, double rate) {
    add({0, calibration_hold, rate, true});
    add({45 * degree, calibration_hold, rate, true});
    add({-45 * degree, calibration_hold, rate, true});
  }

  // Sweep from `from` to `to` (rad) in steps of `step`, holding each stop `hold` seconds.
  void addSweep(double from, double to, double step, double hold, double rate) {
    const int steps = static_cast<int>((to - from) / step + 0.5);
    for (int i = 0; i <= steps; ++i) add({from + i * step, hold, rate, false});
  }

  // §5: calibration, then -180° to 180° in 5° steps, 1000 samples (1 s at 1 kHz) at each.
  static MotionProfile section5(double rate = 30 * degree) {
    MotionProfile profile;
    profile.addCalibration(1.0, rate);
    profile.add({0, 1.0, rate, false});
    profile.addSweep(-180 * degree, 180 * degree, 5 * degree, 1.0, rate);
    return profile;
  }

  // §7: three calibration rotations, then -180° to 180° with a 1 s pause every 10°.
  static MotionProfile section7(double rate = 30 * degree) {
    MotionProfile profile;
    profile.addCalibration(1.0, rate);
    profile.add({0, 1.0, rate, false});
    profile.addSweep(-180 * degree, 180 * degree, 10 * degree, 1.0, rate);
    return profile;
  }
};

}  // namespace rams::sim
