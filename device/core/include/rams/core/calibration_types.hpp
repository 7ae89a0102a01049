// What a calibration produces and how it can fail.
#pragma once

#include <cstdint>

#include "rams/core/types.hpp"

namespace rams::core {

enum class CalibrationRejection : uint8_t {
  none,
  positions_too_close,          // stops not far enough apart around the axis
  too_few_stationary_samples,   // stops too short to average gravity
  axis_too_steep,               // axis so close to vertical that gravity barely moves (§6)
  inconsistent_positions,       // stationary gravity readings do not lie on one plane (slip, bumps)
  gyro_disagrees,               // axis from gravity and axis from the gyroscope differ
  cancelled,                    // cancelCalibration() was called
  too_few_positions,            // fewer than three usable stops were seen
  not_finished,                 // calibration still running or never started
};

// A sentence a person understands. The numbers quoted are the defaults of CalibrationParams; the actual
// thresholds in force are in CalibrationResult (required_separation, ...).
inline const char* describe(CalibrationRejection r) {
  switch (r) {
    case CalibrationRejection::none: return "calibration accepted";
    case CalibrationRejection::positions_too_close:
      return "calibration positions are too close together: rotate the surface at least 10 degrees between "
             "stops (three stops spread over 30 degrees or more give the best axis)";
    case CalibrationRejection::too_few_stationary_samples:
      return "the surface was not held still long enough: hold each calibration position for at least 1 s "
             "(0.5 s is the minimum)";
    case CalibrationRejection::axis_too_steep:
      return "the hinge axis is steeper than 80 degrees above the horizontal: gravity hardly changes as the "
             "surface rotates, so the accelerometer cannot see the angle (keep the axis below 60 degrees)";
    case CalibrationRejection::inconsistent_positions:
      return "the stationary gravity readings do not lie on one circle about a fixed axis: the sensor may have "
             "slipped or been bumped; re-mount it firmly and calibrate again";
    case CalibrationRejection::gyro_disagrees:
      return "the axis seen by the gyroscope while moving differs from the axis found from gravity: the sensor "
             "may be loose or the surface does not rotate about a fixed hinge";
    case CalibrationRejection::cancelled: return "calibration cancelled";
    case CalibrationRejection::too_few_positions:
      return "fewer than three distinct stationary positions were captured: stop the surface at three "
             "positions at least 10 degrees apart";
    case CalibrationRejection::not_finished: return "calibration has not finished";
  }
  return "unknown calibration result";
}

// Bits of CalibrationResult::warnings.
enum CalibrationWarning : uint16_t {
  warning_axis_steep = 1u << 0,        // axis above CalibrationParams::warn_elevation (60°): lower accuracy
  warning_gyro_axis_used = 1u << 1,    // the gyroscope axis replaced the gravity axis (fallback)
  warning_centre_poor = 1u << 2,       // positions too clustered for the gravity-circle centre; prior used
  warning_gyro_unchecked = 1u << 3,    // too little motion to cross-check with the gyroscope
  warning_positions_merged = 1u << 4,  // some stops were at the same position and were merged
  warning_spread_small = 1u << 5,      // the stops span less than CalibrationParams::weak_spread (20°)
  warning_axis_uncertain = 1u << 6,    // axis_sigma above CalibrationParams::weak_axis_sigma (0.1°)
};
// A result with any of these is weak: a device holds it for an explicit "accept anyway".
inline constexpr uint16_t weak_calibration_warnings = warning_axis_steep | warning_gyro_axis_used |
                                                      warning_positions_merged | warning_spread_small |
                                                      warning_axis_uncertain;

template <class S> struct AxisEstimate {
  // Unit axis in B. Its sign says which way θ is positive: paper mode keeps §2.1 (v_x >= 0; v_y > 0 if
  // v_x == 0); the other modes keep the sign they were given, or the one orientAxis() chose at calibration.
  Vector3<S> v = Vector3<S>::UnitX();
  Vector3<S> centre = Vector3<S>::Zero();  // m/s², centre of the gravity circle in B; zero = paper model
  S plane_residual{};         // m/s², RMS distance of the position means from the fitted plane
  S spread{};                 // rad, largest rotation between captured positions about v
  S elevation{};              // rad, angle of v above the horizontal (asin |v·ĝ|)
  S gyro_axis_angle = S(-1);  // rad, angle between gyro axis and v; negative = not available
  S axis_sigma{};             // rad, predicted 1-sigma direction error of v from the position noise
  S centre_sigma{};           // m/s², predicted 1-sigma of the in-plane centre (0 when not estimated)
  uint8_t positions_used = 0;
  bool centre_estimated = false;  // centre comes from a circle fit (else it is the paper model)
  bool from_gyro = false;         // v comes from the gyroscope (fallback)
};

template <class S> struct CalibrationProgress {
  uint8_t positions_captured = 0;
  uint8_t positions_needed = 3;
  bool stationary = false;
  bool active = false;
};

template <class S> struct CalibrationResult {
  bool accepted = false;  // the fit gave an axis (with hold_for_acceptance it waits in proposal_pending)
  CalibrationRejection reason = CalibrationRejection::not_finished;
  AxisEstimate<S> axis{};
  uint16_t warnings = 0;        // CalibrationWarning bits
  S required_separation{};      // rad, the separation in force (for messages)
};

}  // namespace rams::core
