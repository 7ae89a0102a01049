#include "rams/host/translate.hpp"

#include <cmath>
#include <iomanip>
#include <numbers>
#include <optional>
#include <sstream>

#include "rams/host/device_names.hpp"
#include "rams/host/codec.hpp"

namespace rams::host {

namespace json = proto::json;

namespace {

template <std::size_t N>
std::array<double, N> toDouble(const std::array<float, N>& in) {
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = in[i];
  return out;
}

// Reads an optional finite number from command args; error sentence if present but wrong.
std::optional<std::string> number(const nlohmann::json& args, const char* key, std::optional<double>& out) {
  const auto found = args.find(key);
  if (found == args.end()) return std::nullopt;
  if (!found->is_number() || !std::isfinite(found->get<double>())) return std::string(key) + ": expected a finite number";
  out = found->get<double>();
  return std::nullopt;
}

// Reads an optional boolean from command args; error sentence if present but not true/false.
std::optional<std::string> boolean(const nlohmann::json& args, const char* key, std::optional<bool>& out) {
  const auto found = args.find(key);
  if (found == args.end() || found->is_null()) return std::nullopt;
  if (!found->is_boolean()) return std::string(key) + ": expected true or false";
  out = found->get<bool>();
  return std::nullopt;
}

// The device's codes by number; a code from a newer device that this gateway does not name falls back.
json::ZeroSource zeroSource(proto::ZeroSource source) {
  const auto value = static_cast<std::uint8_t>(source);
  return value <= static_cast<std::uint8_t>(json::ZeroSource::field_tool) ? static_cast<json::ZeroSource>(value)
                                                                          : json::ZeroSource::unknown;
}

std::optional<json::CalibrationState> calibrationState(proto::CalibrationState state) {
  const auto value = static_cast<std::uint8_t>(state);
  if (value > static_cast<std::uint8_t>(json::CalibrationState::expired)) return std::nullopt;
  return static_cast<json::CalibrationState>(value);
}

std::optional<std::string> vector3(const nlohmann::json& args, const char* key, std::optional<std::array<float, 3>>& out) {
  const auto found = args.find(key);
  if (found == args.end()) return std::nullopt;
  if (!found->is_array() || found->size() != 3) return std::string(key) + ": expected an array of 3 numbers";
  std::array<float, 3> value{};
  for (std::size_t i = 0; i < 3; ++i) {
    if (!(*found)[i].is_number() || !std::isfinite((*found)[i].get<double>()))
      return std::string(key) + "[" + std::to_string(i) + "]: expected a finite number";
    value[i] = static_cast<float>((*found)[i].get<double>());
  }
  out = value;
  return std::nullopt;
}
}  // namespace

json::DeviceHello helloToJson(const proto::Hello& hello, std::int64_t t_ns) {
  json::DeviceHello out;
  out.device = host::toString(hello.serial_number);
  out.firmware_version = host::toString(hello.firmware_version);
  out.accel_chip_id = hello.accel_chip_id;
  out.gyro_chip_id = hello.gyro_chip_id;
  out.sample_rate_hz = hello.sample_rate_hz > 0 ? hello.sample_rate_hz : 1;
  out.output_rate_hz = hello.output_rate_hz > 0 ? hello.output_rate_hz : 1;
  out.raw_streaming = (hello.flags & proto::hello_flags::raw_streaming) != 0;
  if (hello.flags & proto::hello_flags::axis_valid) {
    out.axis = toDouble(hello.axis);
    out.centre_mps2 = toDouble(hello.centre);
  }
  if (hello.flags & proto::hello_flags::zero_valid) out.zero_reference_mps2 = toDouble(hello.zero_reference);
  out.t_ns = t_ns;
  out.invert = (hello.flags & proto::hello_flags::inverted) != 0;
  out.proposal_pending = (hello.flags & proto::hello_flags::proposal_pending) != 0;
  out.calibrating = (hello.flags & proto::hello_flags::calibrating) != 0;
  out.zero_source = zeroSource(hello.zero_source);
  return out;
}

json::CalibrationResult calibrationResultToJson(const proto::CalibrationResult& result) {
  json::CalibrationResult out;
  auto state = calibrationState(result.state);
  // A first-version device sends no state (it decodes as rejected): its accepted axis was stored and in use.
  if (state == json::CalibrationState::rejected && result.accepted != 0) state = json::CalibrationState::applied;
  out.state = state.value_or(result.accepted != 0 ? json::CalibrationState::proposed : json::CalibrationState::rejected);
  out.accepted = out.state == json::CalibrationState::proposed || out.state == json::CalibrationState::applied;
  if (out.state == json::CalibrationState::rejected) {
    out.reason = result.reason == proto::CalibrationRejectionCode::none ? "unknown" : rejectionName(result.reason);
  } else {
    out.reason = "none";
  }
  out.axis = toDouble(result.axis);
  out.centre_mps2 = toDouble(result.centre);
  out.warnings = result.warnings;
  out.weak = proto::isWeakCalibration(result.warnings);
  for (unsigned bit = 0; bit < 16; ++bit) {
    const auto mask = static_cast<std::uint16_t>(1u << bit);
    if ((result.warnings & mask) == 0) continue;
    if (proto::isWeakCalibration(mask)) {
      const char* name = proto::calibrationWarningName(mask);
      out.weak_reasons.emplace_back(name != nullptr ? name : "warning_bit_" + std::to_string(bit));
    }
    if (const char* advice = proto::describeCalibrationWarning(mask); advice != nullptr && *advice != 0)
      out.advice.emplace_back(advice);
  }
  out.zero_action = result.zero_action == proto::ZeroAction::set_at_first_position
                        ? json::ZeroAction::set_at_first_position
                        : json::ZeroAction::kept;
  out.quality.plane_residual_mps2 = result.plane_residual_mps2;
  out.quality.spread_rad = result.spread_rad;
  out.quality.elevation_rad = result.elevation_rad;
  out.quality.gyro_axis_angle_rad = result.gyro_axis_angle_rad < 0 ? -1.0 : result.gyro_axis_angle_rad;
  out.quality.axis_sigma_rad = result.axis_sigma_rad;
  out.quality.positions_used = result.positions_used;
  return out;
}

std::string faultMessage(const proto::Fault& fault) {
  std::ostringstream message;
  if (fault.code == proto::FaultCode::angle_step) {
    // detail is the step in microradians; degrees here because this sentence is read by people.
    message << proto::describe(fault.code) << ": the reading changed by " << std::fixed << std::setprecision(3)
            << fault.detail * 1e-6 * 180.0 / std::numbers::pi << " deg within one sample while stationary (step "
            << fault.count << " since boot)";
  } else {
    message << proto::describe(fault.code) << (fault.active ? " (raised)" : " (cleared)") << ", count "
            << fault.count << ", detail 0x" << std::hex << fault.detail;
  }
  return message.str();
}

std::variant<std::string, DeviceCommand> encodeCommand(const json::Command& command) {
  const auto& args = command.args;
  std::optional<std::string> error;
  switch (command.kind) {
    case json::CommandKind::calibrate: {
      std::optional<double> positions;
      if ((error = number(args, "positions_needed", positions))) return *error;
      if (positions && (*positions < 0 || *positions > 255)) return std::string("positions_needed: expected 0..255");
      proto::StartCalibration start;
      start.positions_needed = static_cast<std::uint8_t>(positions.value_or(0));
      return start;
    }
    case json::CommandKind::cancel_calibration:
      return proto::CancelCalibration{};
    case json::CommandKind::zero: {
      proto::SetZero zero;
      zero.source = proto::ZeroSource::remote;
      return zero;
    }
    case json::CommandKind::reboot:
      return proto::Reboot{};
    case json::CommandKind::accept_calibration: {
      std::optional<bool> accept_weak, reset_zero;
      if ((error = boolean(args, "accept_weak", accept_weak)) || (error = boolean(args, "reset_zero", reset_zero)))
        return *error;
      proto::AcceptCalibration accept;
      accept.flags = static_cast<std::uint8_t>((accept_weak.value_or(false) ? proto::accept_flags::accept_weak : 0) |
                                               (reset_zero.value_or(false) ? proto::accept_flags::reset_zero : 0));
      accept.source = proto::ZeroSource::remote;
      return accept;
    }
    case json::CommandKind::discard_calibration:
      return proto::DiscardCalibration{};
    case json::CommandKind::set_axis: {
      std::optional<std::array<float, 3>> axis, centre;
      std::optional<bool> invert;
      if ((error = vector3(args, "axis", axis)) || (error = vector3(args, "centre_mps2", centre)) ||
          (error = boolean(args, "invert", invert)))
        return *error;
      if (!axis) return std::string("axis: required");
      proto::SetAxis set;
      set.axis = *axis;
      set.centre = centre.value_or(std::array<float, 3>{});
      set.invert = invert.value_or(false) ? 1 : 0;
      return set;
    }
    case json::CommandKind::set_config: {
      proto::SetConfig set;
      std::optional<double> rate, raw, gyro, accel, separation;
      std::optional<bool> invert;
      if ((error = boolean(args, "invert", invert)) || (error = number(args, "output_rate_hz", rate)) ||
          (error = number(args, "stationary_rate_threshold_radps", gyro)) ||
          (error = number(args, "stationary_accel_variance_m2ps4", accel)) ||
          (error = number(args, "min_position_separation_rad", separation)))
        return *error;
      if (const auto found = args.find("raw_streaming"); found != args.end() && found->is_boolean()) {
        raw = found->get<bool>() ? 1.0 : 0.0;
      } else if ((error = number(args, "raw_streaming", raw))) {
        return *error;
      }
      if (rate) set.fields |= proto::config_fields::output_rate, set.output_rate_hz = static_cast<float>(*rate);
      if (raw) set.fields |= proto::config_fields::raw_streaming, set.raw_streaming = *raw != 0 ? 1 : 0;
      if (gyro)
        set.fields |= proto::config_fields::stationary_rate_threshold,
            set.stationary_rate_threshold_radps = static_cast<float>(*gyro);
      if (accel)
        set.fields |= proto::config_fields::stationary_accel_variance,
            set.stationary_accel_variance_m2ps4 = static_cast<float>(*accel);
      if (separation)
        set.fields |= proto::config_fields::min_position_separation,
            set.min_position_separation_rad = static_cast<float>(*separation);
      if (invert) set.fields |= proto::config_fields::invert, set.invert = *invert ? 1 : 0;
      if (set.fields == 0) return std::string("args: no known configuration field given");
      return set;
    }
  }
  return std::string("kind: not a command this gateway knows");
}

}  // namespace rams::host
