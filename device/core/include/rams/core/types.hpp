// Basic types of the angle engine. Frames and symbols as in Wang et al., Sensors 2022: B is the IMU frame,
// v the hinge axis in B, theta the rotation angle about v. SI units throughout (m/s², rad/s, rad, s).
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace rams::core {

template <class S> using Vector3 = Eigen::Matrix<S, 3, 1>;
template <class S> using Vector2 = Eigen::Matrix<S, 2, 1>;
template <class S> using Matrix3 = Eigen::Matrix<S, 3, 3>;

// Standard gravity, m/s²; only used for defaults and for expressing thresholds in g.
template <class S> inline constexpr S standard_gravity = S(9.80665);
template <class S> inline constexpr S pi = S(3.14159265358979323846);
template <class S> constexpr S degrees(S deg) { return deg * pi<S> / S(180); }

// One time-aligned sample in frame B.
template <class S> struct ImuSample {
  S t{};               // s, monotonic (may jitter, may have gaps)
  Vector3<S> accel{};  // m/s², specific force
  Vector3<S> gyro{};   // rad/s
};

// paper    = Wang et al. as written (eqs. 21-33, Algorithm A1);
// improved = robust ZVD, least-squares axis with gravity-circle centre, bias ZARU, exact angle measurement;
// cao      = accelerometer-only baseline of ref. [16] (no gyroscope in the angle).
enum class EstimatorMode : uint8_t { paper, improved, cao };

// Bits of AngleOutput::status.
enum AngleStatus : uint16_t {
  axis_valid = 1u << 0,          // an axis is set (calibrated or given); theta means something
  zero_set = 1u << 1,            // the zero reference (ā₀) is captured
  calibrating = 1u << 2,         // a calibration is capturing positions
  slip_suspected = 1u << 3,      // gyro axis or stationary gravity no longer fits the calibrated axis: re-calibrate
  saturated = 1u << 4,           // a sensor channel is at its range limit in this sample
  gap = 1u << 5,                 // time step longer than EkfParams::max_time_step: sigma inflated
  input_rejected = 1u << 6,      // sample had NaN/Inf or non-increasing time and was ignored
  axis_steep = 1u << 7,          // axis more than CalibrationParams::warn_elevation above horizontal
  gyro_axis_used = 1u << 8,      // axis comes from the gyroscope (fallback), not from stationary gravity
  centre_estimated = 1u << 9,    // gravity-circle centre (accelerometer bias) is in the measurement model
  awaiting_stop = 1u << 10,      // axis known but no angle yet (it starts at the next stop): theta, sigma meaningless
  step_detected = 1u << 11,      // theta moved by more than AngleEngineParams::step_sigmas sigma in one sample
                                 //   while stationary, with nothing (zero, refit, acceptance) to explain it
  proposal_pending = 1u << 12,   // a calibration result waits for acceptProposal/discardProposal; theta still
                                 //   uses the previous axis and zero
};

}  // namespace rams::core
