// The device's side of every protocol command (proto/README.md, command contract): reading commands from the
// link, checking their arguments against proto/command_limits.hpp, ack or nack, and what each does. A command
// that changes settings stores them first and changes nothing when the flash write fails (nack storage_error).
// The calibration's answers (accept, and the results it sends) are in calibration_transaction.cpp.
#include <cmath>

#include "rams/app/application.hpp"
#include "rams/app/engine_settings.hpp"
#include "rams/proto/command_limits.hpp"

namespace rams::app {
namespace {
using proto::ResultCode;
namespace limits = proto::command_limits;

bool finite(float value) { return std::isfinite(value); }
}  // namespace

void Application::poll() {
  if (reboot_pending_) return;
  uint8_t chunk[64];
  // Bounded: at most 8 chunks per call, the rest waits for the next call.
  for (int round = 0; round < 8; ++round) {
    const size_t count = link_.read(chunk, sizeof chunk);
    if (count == 0) break;
    decoder_.feed(chunk, count, [this](const proto::DecodedFrame& frame) { handleFrame(frame); });
    if (reboot_pending_) break;
  }
}

void Application::ack(const proto::DecodedFrame& frame) {
  proto::Ack message;
  message.command_sequence = frame.header.sequence;
  message.command_type = frame.header.type;
  send(message, now_us_);
}

void Application::nack(const proto::DecodedFrame& frame, ResultCode result) {
  proto::Nack message;
  message.command_sequence = frame.header.sequence;
  message.command_type = frame.header.type;
  message.result = result;
  send(message, now_us_);
}

void Application::handleFrame(const proto::DecodedFrame& frame) {
  using proto::MessageType;
  switch (frame.header.type) {
    case MessageType::ping:
      return ping(frame);
    case MessageType::get_info:
      ack(frame);
      return sendHello();
    case MessageType::start_calibration:
      return startCalibration(frame);
    case MessageType::cancel_calibration:
      return cancelCalibration(frame);
    case MessageType::accept_calibration:
      return acceptCalibration(frame);
    case MessageType::discard_calibration:
      if (!engine_.proposalPending()) return nack(frame, ResultCode::no_proposal);
      ack(frame);
      return discardProposal(proto::CalibrationState::discarded);
    case MessageType::set_zero:
      return setZero(frame);
    case MessageType::set_axis:
      return setAxis(frame);
    case MessageType::set_config:
      return setConfig(frame);
    case MessageType::reboot:
      return rebootSoon(frame);
    default:
      // Device -> host types (or anything this firmware has no handler for).
      return nack(frame, ResultCode::unknown_command);
  }
}

void Application::ping(const proto::DecodedFrame& frame) {
  proto::Ping ping;
  if (!proto::decodePayload(frame, ping)) return nack(frame, ResultCode::malformed);
  ack(frame);
  proto::Pong pong;
  pong.nonce = ping.nonce;
  send(pong, now_us_);
}

void Application::startCalibration(const proto::DecodedFrame& frame) {
  proto::StartCalibration command;
  if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
  if (!limits::positionsNeededValid(command.positions_needed)) return nack(frame, ResultCode::invalid_argument);
  if (engine_.calibrationProgress().active) return nack(frame, ResultCode::busy);
  if (sensors_.accelHealth() != SensorHealth::ok || sensors_.gyroHealth() != SensorHealth::ok)
    return nack(frame, ResultCode::busy);
  ack(frame);
  if (engine_.proposalPending()) discardProposal(proto::CalibrationState::discarded);
  if (command.positions_needed != 0 && command.positions_needed != engine_.params().calibration.positions_needed) {
    // Other thresholds need another engine: it resumes from the stored axis and zero at the next stop.
    applySettings(command.positions_needed);
  }
  engine_.startCalibration();
  zero_save_pending_ = false;
  last_progress_ = {};
  last_progress_us_ = 0;
}

void Application::cancelCalibration(const proto::DecodedFrame& frame) {
  // Cancelling while the result waits for an answer is a discard: either way the previous axis stays.
  if (engine_.proposalPending()) {
    ack(frame);
    return discardProposal(proto::CalibrationState::discarded);
  }
  if (!engine_.calibrationProgress().active) return nack(frame, ResultCode::invalid_argument);
  ack(frame);
  engine_.cancelCalibration();
}

void Application::setZero(const proto::DecodedFrame& frame) {
  proto::SetZero command;
  if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
  if (!settings_.axis_valid) return nack(frame, ResultCode::not_calibrated);
  ack(frame);
  engine_.setZero();
  zero_save_pending_ = true;
  pending_zero_source_ = command.source;
}

void Application::setAxis(const proto::DecodedFrame& frame) {
  proto::SetAxis command;
  if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
  float norm_squared = 0;
  for (float component : command.axis) norm_squared += component * component;
  bool all_finite = true;
  for (int i = 0; i < 3; ++i) all_finite = all_finite && finite(command.axis[i]) && finite(command.centre[i]);
  if (!all_finite || std::fabs(std::sqrt(norm_squared) - 1.0f) > static_cast<float>(limits::kAxisUnitTolerance) ||
      !limits::flagValid(command.invert))
    return nack(frame, ResultCode::invalid_argument);
  if (engine_.calibrationProgress().active) return nack(frame, ResultCode::busy);
  const Settings previous = settings_;
  settings_.axis_valid = 1;
  settings_.axis = command.axis;
  settings_.centre = command.centre;
  settings_.invert = command.invert;
  settings_.zero_valid = 0;
  settings_.zero_source = 0;
  if (!persist()) {
    settings_ = previous;
    return nack(frame, ResultCode::storage_error);
  }
  ack(frame);
  if (engine_.proposalPending()) discardProposal(proto::CalibrationState::discarded);
  engine_.setAxis(axisFromSettings(settings_));
  zero_save_pending_ = false;
}

ResultCode Application::configured(const proto::SetConfig& command, Settings& updated, bool& engine_changed) const {
  namespace fields = proto::config_fields;
  if (command.fields & fields::output_rate) {
    // The protocol's range, and at most this device's sample rate (it decimates, never interpolates).
    if (!limits::output_rate_hz.contains(command.output_rate_hz) || command.output_rate_hz > kSampleRateHz)
      return ResultCode::invalid_argument;
    updated.output_rate_hz = command.output_rate_hz;
  }
  if (command.fields & fields::raw_streaming) {
    if (!limits::flagValid(command.raw_streaming)) return ResultCode::invalid_argument;
    updated.raw_streaming = command.raw_streaming;
  }
  if (command.fields & fields::invert) {
    if (!limits::flagValid(command.invert)) return ResultCode::invalid_argument;
    updated.invert = command.invert;
  }
  if (command.fields & fields::stationary_rate_threshold) {
    if (!limits::stationary_rate_threshold_radps.contains(command.stationary_rate_threshold_radps))
      return ResultCode::invalid_argument;
    updated.stationary_rate_threshold_radps = command.stationary_rate_threshold_radps;
    engine_changed = true;
  }
  if (command.fields & fields::stationary_accel_variance) {
    if (!limits::stationary_accel_variance_m2ps4.contains(command.stationary_accel_variance_m2ps4))
      return ResultCode::invalid_argument;
    updated.stationary_accel_variance_m2ps4 = command.stationary_accel_variance_m2ps4;
    engine_changed = true;
  }
  if (command.fields & fields::min_position_separation) {
    if (!limits::min_position_separation_rad.contains(command.min_position_separation_rad))
      return ResultCode::invalid_argument;
    updated.min_position_separation_rad = command.min_position_separation_rad;
    engine_changed = true;
  }
  if (engine_changed && engine_.calibrationProgress().active) return ResultCode::busy;
  return ResultCode::ok;
}

void Application::setConfig(const proto::DecodedFrame& frame) {
  proto::SetConfig command;
  if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
  Settings updated = settings_;
  bool engine_changed = false;
  if (const ResultCode checked = configured(command, updated, engine_changed); checked != ResultCode::ok)
    return nack(frame, checked);
  const Settings previous = settings_;
  settings_ = updated;
  if (!persist()) {
    settings_ = previous;
    return nack(frame, ResultCode::storage_error);
  }
  ack(frame);
  if (engine_changed) applySettings();  // new thresholds: a fresh engine with the stored axis; the zero is re-taken
  decimation_counter_ = 0;
  if (command.fields & proto::config_fields::invert) sendHello();
}

void Application::rebootSoon(const proto::DecodedFrame& frame) {
  proto::Reboot command;
  if (!proto::decodePayload(frame, command) || command.magic != proto::Reboot::kMagic)
    return nack(frame, ResultCode::malformed);
  ack(frame);
  // Give the link time to carry the ack out before the reset.
  reboot_pending_ = true;
  reboot_at_us_ = now_us_ + 200000;
}

}  // namespace rams::app
