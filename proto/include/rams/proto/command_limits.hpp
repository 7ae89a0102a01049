// The ranges of every settable command argument, once: the JSON command parser (proto/json, which answers a
// REST POST with 400 naming the field and the range) and the device's own checks of set_config, set_axis and
// start_calibration (device/app) read them from here, so a value one accepts the other accepts too.
// Freestanding: constexpr data only, no heap, no exceptions (the firmware includes it).
#pragma once

#include <cstdint>

namespace rams::proto::command_limits {

// A closed or half-open interval of a float argument, in the unit its name carries.
struct Range {
  const char* field;    // the JSON argument's name (args.<field>)
  double minimum;
  double maximum;
  bool minimum_excluded;  // true: (minimum, maximum]; false: [minimum, maximum]
  const char* unit;     // unit as written in the error sentence ("Hz", "rad", ...)

  template <class Number>
  constexpr bool contains(Number x) const {
    // NaN fails both comparisons, so it is never in range.
    const bool above = minimum_excluded ? x > static_cast<Number>(minimum) : x >= static_cast<Number>(minimum);
    return above && x <= static_cast<Number>(maximum);
  }
};

inline constexpr double kPi = 3.14159265358979323846;

// set_config (proto::SetConfig). The device also caps the output rate at its own sample rate.
inline constexpr Range output_rate_hz{"output_rate_hz", 0.0, 1e6, true, "Hz"};
inline constexpr Range stationary_rate_threshold_radps{"stationary_rate_threshold_radps", 0.0, 1e3, true, "rad/s"};
inline constexpr Range stationary_accel_variance_m2ps4{"stationary_accel_variance_m2ps4", 0.0, 1e6, true, "m^2/s^4"};
// An angle between two positions about one axis is at most half a turn.
inline constexpr Range min_position_separation_rad{"min_position_separation_rad", 0.0, kPi, true, "rad"};

// set_axis (proto::SetAxis): |axis| = 1 within this; each centre component within +-kMaxCentreMps2.
inline constexpr double kAxisUnitTolerance = 1e-3;
inline constexpr double kMaxCentreMps2 = 1e3;

// start_calibration: 0 = the device's default, else at least three stops (a plane needs three points).
inline constexpr std::uint8_t kMinPositionsNeeded = 3;
inline constexpr bool positionsNeededValid(unsigned positions) {
  return positions == 0 || (positions >= kMinPositionsNeeded && positions <= 255);
}

// Flags of set_config / set_axis / accept_calibration: u8 0 or 1 on the wire; in JSON true/false or 0/1.
inline constexpr bool flagValid(unsigned value) { return value <= 1; }

}  // namespace rams::proto::command_limits
