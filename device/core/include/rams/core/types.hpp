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
  accel_refused = 1u << 13,      // an accelerometer update was refused (AngleOutput::refusal says why): stationary,
                                 //   this sample's; moving, the delayed one of lever_model.hpp. theta is carried
                                 //   by the gyroscope
  zero_rate_refused = 1u << 14,  // stationary, but the zero-rate (gyro bias) update was refused (refusal says why)
  onset_rolled_back = 1u << 15,  // a stop ended, or a slow onset showed in its rate (UpdateRefusal::onset_rate):
                                 //   the updates of its last moments were undone (the move had begun before the
                                 //   detector saw it); or the accelerometer was refused in a row as a stop began:
                                 //   its first updates were undone (the arriving move had not ended);
                                 //   theta may change by more than 5 sigma here
};

// Why an update was refused in this sample (AngleOutput::refusal); accel_refused / zero_rate_refused say which.
enum class UpdateRefusal : uint8_t {
  none,
  off_gravity_model,   // the reading is off the calibrated gravity circle (lever arm, impact, vibration)
  accel_innovation,    // the accelerometer's angle disagrees with the filter by more than the innovation gate
  bias_prior,          // the stop's mean rate is beyond the gyro's specified bias: the surface is turning slowly
  rate_innovation,     // the gyro sample disagrees with the bias estimate by more than the innovation gate
  lever_model_misfit,  // moving: the reading is not gravity plus the hinge's lever-arm terms (chi-square gate):
                       //   an impact, flutter or vibration beyond the estimated noise, or a surface not on a hinge
  saturated_window,    // moving: a gyro channel saturated in the window the rate's slope is taken over
  onset_rate,          // stationary by the detector, but the rate along the axis is beyond its noise: a slow onset
                       //   (or arrival), whose tangential acceleration is in the accelerometer
};

inline const char* describe(UpdateRefusal refusal) {
  switch (refusal) {
    case UpdateRefusal::none: return "no update refused";
    case UpdateRefusal::off_gravity_model:
      return "accelerometer reading off the calibrated gravity circle (lever arm, impact or vibration)";
    case UpdateRefusal::accel_innovation:
      return "accelerometer angle disagrees with the filter beyond its innovation gate";
    case UpdateRefusal::bias_prior:
      return "mean rate of the stop beyond the gyro's specified bias: the surface was turning slowly";
    case UpdateRefusal::rate_innovation: return "gyro sample disagrees with the bias estimate beyond its gate";
    case UpdateRefusal::lever_model_misfit:
      return "accelerometer while moving is not gravity plus the hinge's lever-arm terms (impact, flutter or vibration)";
    case UpdateRefusal::saturated_window: return "gyro saturated while moving: the rate's slope is unknown";
    case UpdateRefusal::onset_rate:
      return "rate beyond its noise at a stop: a slow onset (lever-arm acceleration)";
  }
  return "?";
}

}  // namespace rams::core
