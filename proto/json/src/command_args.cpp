// The arguments of each command kind, read once with the ranges of rams/proto/command_limits.hpp (the device
// checks the same ranges). Unknown keys are ignored like unknown fields; the first problem names its field.
#include <string>

#include "reader.hpp"

namespace rams::proto::json {
namespace {

using detail::Reader;
namespace limits = command_limits;

CalibrateArgs readCalibrate(Reader& a) {
  CalibrateArgs out;
  const auto needed = a.integer<std::uint32_t>("positions_needed", false, 0, 255);
  if (a.ok() && !limits::positionsNeededValid(needed)) {
    a.fail(ErrorCode::out_of_range, a.path("positions_needed"),
           "must be 0 (device default) or at least " + std::to_string(limits::kMinPositionsNeeded));
  }
  out.positions_needed = static_cast<std::uint8_t>(needed);
  return out;
}

SetConfigArgs readSetConfig(Reader& a) {
  SetConfigArgs out;
  out.invert = a.flag("invert");
  out.output_rate_hz = a.number(limits::output_rate_hz);
  out.raw_streaming = a.flag("raw_streaming");
  out.stationary_rate_threshold_radps = a.number(limits::stationary_rate_threshold_radps);
  out.stationary_accel_variance_m2ps4 = a.number(limits::stationary_accel_variance_m2ps4);
  out.min_position_separation_rad = a.number(limits::min_position_separation_rad);
  if (a.ok() && out == SetConfigArgs{}) {
    a.fail(ErrorCode::missing_field, "args",
           "at least one of invert, output_rate_hz, raw_streaming, stationary_rate_threshold_radps, "
           "stationary_accel_variance_m2ps4, min_position_separation_rad is required");
  }
  return out;
}

SetAxisArgs readSetAxis(Reader& a) {
  SetAxisArgs out;
  std::optional<std::array<double, 3>> axis;
  detail::readAxis(a, "axis", true, axis);
  if (axis) out.axis = *axis;
  bool centre_present = false;
  const auto centre = a.vector<3>("centre_mps2", false, limits::kMaxCentreMps2, centre_present);
  if (centre_present) out.centre_mps2 = centre;
  out.invert = a.flag("invert").value_or(false);
  return out;
}

AcceptCalibrationArgs readAcceptCalibration(Reader& a) {
  AcceptCalibrationArgs out;
  out.accept_weak = a.flag("accept_weak").value_or(false);
  out.reset_zero = a.flag("reset_zero").value_or(false);
  return out;
}

CommandArgs readArgs(Reader& a, CommandKind kind) {
  switch (kind) {
    case CommandKind::calibrate: return readCalibrate(a);
    case CommandKind::cancel_calibration: return CancelCalibrationArgs{};
    case CommandKind::zero: return ZeroArgs{};
    case CommandKind::set_config: return readSetConfig(a);
    case CommandKind::reboot: return RebootArgs{};
    case CommandKind::set_axis: return readSetAxis(a);
    case CommandKind::accept_calibration: return readAcceptCalibration(a);
    case CommandKind::discard_calibration: return DiscardCalibrationArgs{};
  }
  a.fail(ErrorCode::invalid_value, "kind", "not a command kind");
  return CalibrateArgs{};
}

}  // namespace

std::variant<ParseError, CommandArgs> parseCommandArgs(CommandKind kind, const nlohmann::json& args) {
  static const nlohmann::json kNoArguments = nlohmann::json::object();
  ParseError error;
  if (!args.is_null() && !args.is_object()) {
    return ParseError{ErrorCode::wrong_type, "args", "args: must be an object", ""};
  }
  const Limits limits;
  Reader a(args.is_null() ? kNoArguments : args, limits, error, "args.");
  CommandArgs out = readArgs(a, kind);
  if (!a.ok()) return error;
  return out;
}

}  // namespace rams::proto::json
