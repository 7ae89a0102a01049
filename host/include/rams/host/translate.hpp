#pragma once
// Binary device messages <-> JSON protocol messages: what the gateway relays up and the commands it encodes down.
// Pure functions (no I/O), so that every field's translation is tested on its own (tests/gateway/translate_test).
#include <cstdint>
#include <string>
#include <variant>

#include "rams/proto/device_messages.hpp"
#include "rams/proto/frame_codec.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host {

/// The hello's fields as device_hello (device = its serial, t_ns = when the gateway received it).
proto::json::DeviceHello helloToJson(const proto::Hello& hello, std::int64_t t_ns);

/// A calibration result as calibration_result, without device, command_id and t_ns (the caller's). A state this
/// gateway does not name is never reported as applied: a fit with an axis is at most a proposal.
proto::json::CalibrationResult calibrationResultToJson(const proto::CalibrationResult& result);

/// Calibration progress as calibration_progress, without device, command_id and t_ns (the caller's).
proto::json::CalibrationProgress calibrationProgressToJson(const proto::CalibrationProgress& progress);

/// A device link's decoder counters as device_status's stats: bad versions, cut COBS blocks and runts count as
/// malformed there.
proto::json::LinkStats linkStatsToJson(const proto::DecoderStats& stats);

/// The sentence stored with a fault event (degrees where a person reads an angle).
std::string faultMessage(const proto::Fault& fault);

using DeviceCommand = std::variant<proto::StartCalibration, proto::CancelCalibration, proto::SetZero, proto::SetAxis,
                                   proto::SetConfig, proto::Reboot, proto::AcceptCalibration, proto::DiscardCalibration>;

/// The binary command for a command's typed arguments (Command::arguments, checked by the JSON parser against
/// rams/proto/command_limits.hpp). Commands from the server are a REST user's: zero and accept_calibration carry
/// ZeroSource remote.
DeviceCommand encodeCommand(const proto::json::CommandArgs& arguments);

}  // namespace rams::host
