#pragma once
// The typed arguments of every command kind (the `args` object of a `command`, proto/README.md section 2.3),
// parsed once (parseCommandArgs in codec.hpp) with the ranges of rams/proto/command_limits.hpp. The server
// validates a REST POST with it, the JSON parser fills Command::arguments with it, and the gateway encodes the
// binary command from it. Adding a command: proto/README.md "Adding a command".
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>

namespace rams::proto::json {

struct CalibrateArgs {
  std::uint8_t positions_needed = 0;  // stops to capture, 0 = the device's setting, else >= 3
  bool operator==(const CalibrateArgs&) const = default;
};
struct CancelCalibrationArgs {
  bool operator==(const CancelCalibrationArgs&) const = default;
};
struct ZeroArgs {
  bool operator==(const ZeroArgs&) const = default;
};
// Absent fields keep the device's value; at least one is present.
struct SetConfigArgs {
  std::optional<double> output_rate_hz;
  std::optional<bool> raw_streaming;
  std::optional<double> stationary_rate_threshold_radps;
  std::optional<double> stationary_accel_variance_m2ps4;
  std::optional<double> min_position_separation_rad;
  std::optional<bool> invert;
  bool operator==(const SetConfigArgs&) const = default;
};
struct RebootArgs {
  bool operator==(const RebootArgs&) const = default;
};
struct SetAxisArgs {
  std::array<double, 3> axis{};         // unit hinge axis v in B (dimensionless)
  std::array<double, 3> centre_mps2{};  // gravity-circle centre in B, m/s^2
  bool invert = false;
  bool operator==(const SetAxisArgs&) const = default;
};
struct AcceptCalibrationArgs {
  bool accept_weak = false;
  bool reset_zero = false;
  bool operator==(const AcceptCalibrationArgs&) const = default;
};
struct DiscardCalibrationArgs {
  bool operator==(const DiscardCalibrationArgs&) const = default;
};

// One alternative per CommandKind, in the enum's order (static_assert next to Command in messages.hpp).
using CommandArgs = std::variant<CalibrateArgs, CancelCalibrationArgs, ZeroArgs, SetConfigArgs, RebootArgs,
                                 SetAxisArgs, AcceptCalibrationArgs, DiscardCalibrationArgs>;

}  // namespace rams::proto::json
