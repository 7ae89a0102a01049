#include "rams/host/translate.hpp"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <optional>
#include <sstream>

#include "rams/host/codec.hpp"
#include "rams/proto/code_names.hpp"

namespace rams::host {

namespace json = proto::json;

namespace {

template <std::size_t N>
std::array<double, N> toDouble(const std::array<float, N>& in) {
  std::array<double, N> out{};
  for (std::size_t i = 0; i < N; ++i) out[i] = in[i];
  return out;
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
    out.reason = result.reason == proto::CalibrationRejectionCode::none ? "unknown" : proto::rejectionName(result.reason);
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

json::CalibrationProgress calibrationProgressToJson(const proto::CalibrationProgress& progress) {
  json::CalibrationProgress out;
  out.positions_captured = progress.positions_captured;
  out.positions_needed = std::max<std::uint32_t>(1, progress.positions_needed);
  out.stationary = (progress.flags & proto::progress_flags::stationary) != 0;
  out.active = (progress.flags & proto::progress_flags::active) != 0;
  return out;
}

json::LinkStats linkStatsToJson(const proto::DecoderStats& stats) {
  json::LinkStats out;
  out.frames = stats.frames;
  out.crc_errors = stats.crc_errors;
  out.oversize = stats.oversize;
  out.unknown_type = stats.unknown_type;
  out.malformed = stats.malformed + stats.bad_version + stats.cobs_errors + stats.runts;
  out.dropped_bytes = stats.dropped_bytes;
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

namespace {
// One overload per CommandArgs alternative: a missing one does not compile. The arguments are already within
// command_limits (parseCommandArgs), so nothing here can fail.
DeviceCommand encode(const json::CalibrateArgs& args) { return proto::StartCalibration{args.positions_needed}; }
DeviceCommand encode(const json::CancelCalibrationArgs&) { return proto::CancelCalibration{}; }
DeviceCommand encode(const json::ZeroArgs&) { return proto::SetZero{proto::ZeroSource::remote}; }
DeviceCommand encode(const json::RebootArgs&) { return proto::Reboot{}; }
DeviceCommand encode(const json::DiscardCalibrationArgs&) { return proto::DiscardCalibration{}; }
DeviceCommand encode(const json::AcceptCalibrationArgs& args) {
  proto::AcceptCalibration accept;
  accept.flags = static_cast<std::uint8_t>((args.accept_weak ? proto::accept_flags::accept_weak : 0) |
                                           (args.reset_zero ? proto::accept_flags::reset_zero : 0));
  accept.source = proto::ZeroSource::remote;
  return accept;
}
DeviceCommand encode(const json::SetAxisArgs& args) {
  proto::SetAxis set;
  for (std::size_t i = 0; i < 3; ++i) {
    set.axis[i] = static_cast<float>(args.axis[i]);
    set.centre[i] = static_cast<float>(args.centre_mps2[i]);
  }
  set.invert = args.invert ? 1 : 0;
  return set;
}
DeviceCommand encode(const json::SetConfigArgs& args) {
  namespace fields = proto::config_fields;
  proto::SetConfig set;
  const auto take = [&](const std::optional<double>& value, std::uint8_t bit, float& out) {
    if (!value) return;
    set.fields |= bit;
    out = static_cast<float>(*value);
  };
  const auto flag = [&](const std::optional<bool>& value, std::uint8_t bit, std::uint8_t& out) {
    if (!value) return;
    set.fields |= bit;
    out = *value ? 1 : 0;
  };
  take(args.output_rate_hz, fields::output_rate, set.output_rate_hz);
  flag(args.raw_streaming, fields::raw_streaming, set.raw_streaming);
  take(args.stationary_rate_threshold_radps, fields::stationary_rate_threshold, set.stationary_rate_threshold_radps);
  take(args.stationary_accel_variance_m2ps4, fields::stationary_accel_variance, set.stationary_accel_variance_m2ps4);
  take(args.min_position_separation_rad, fields::min_position_separation, set.min_position_separation_rad);
  flag(args.invert, fields::invert, set.invert);
  return set;
}
}  // namespace

DeviceCommand encodeCommand(const json::CommandArgs& arguments) {
  return std::visit([](const auto& args) { return encode(args); }, arguments);
}

}  // namespace rams::host
