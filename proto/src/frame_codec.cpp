#include "rams/proto/frame_codec.hpp"

#include "frame_assembly.hpp"

namespace rams::proto {
namespace {

void putLittleEndian(uint8_t* out, uint64_t value, size_t bytes) {
  for (size_t i = 0; i < bytes; ++i) out[i] = static_cast<uint8_t>(value >> (8 * i));
}

uint64_t getLittleEndian(const uint8_t* in, size_t bytes) {
  uint64_t value = 0;
  for (size_t i = 0; i < bytes; ++i) value |= static_cast<uint64_t>(in[i]) << (8 * i);
  return value;
}

}  // namespace

namespace detail {

size_t sealFrame(const FrameHeader& header, uint8_t* raw, size_t payload_size, uint8_t* out, size_t capacity) {
  raw[0] = header.version;
  raw[1] = static_cast<uint8_t>(header.type);
  putLittleEndian(raw + 2, header.sequence, 2);
  putLittleEndian(raw + 4, header.device_time_us, 8);
  const size_t crc_at = kHeaderSize + payload_size;
  putLittleEndian(raw + crc_at, crc32c(raw, crc_at), kCrcSize);
  const size_t stuffed = cobsEncode(raw, crc_at + kCrcSize, out, capacity);
  if (stuffed == 0 || stuffed == capacity) return 0;  // no room for the delimiter
  out[stuffed] = 0;
  return stuffed + 1;
}

}  // namespace detail

size_t encodeFrameFromPayload(const FrameHeader& header, const uint8_t* payload, size_t payload_size,
                              uint8_t* out, size_t capacity) {
  if (payload_size > kMaxPayloadSize) return 0;
  uint8_t raw[kMaxRawFrameSize];
  for (size_t i = 0; i < payload_size; ++i) raw[kHeaderSize + i] = payload[i];
  return detail::sealFrame(header, raw, payload_size, out, capacity);
}

void FrameDecoder::startFrame() {
  size_ = 0;
  wire_bytes_ = 0;
  block_remaining_ = 0;
  block_ends_with_zero_ = false;
  overflow_ = false;
}

void FrameDecoder::reset() {
  stats_.dropped_bytes += wire_bytes_;
  startFrame();
}

bool FrameDecoder::finishFrame(DecodedFrame& frame) {
  const size_t wire_bytes = wire_bytes_;
  if (wire_bytes == 0) return false;  // empty frame between two delimiters: a flush, not an error
  uint64_t* error = nullptr;
  if (overflow_) {
    error = &stats_.oversize;
  } else if (block_remaining_ != 0) {
    error = &stats_.cobs_errors;
  } else if (size_ < kHeaderSize + kCrcSize) {
    error = &stats_.runts;
  } else {
    const size_t crc_at = size_ - kCrcSize;
    const uint8_t type = buffer_[1];
    frame.header.version = buffer_[0];
    frame.header.type = static_cast<MessageType>(type);
    frame.header.sequence = static_cast<uint16_t>(getLittleEndian(buffer_ + 2, 2));
    frame.header.device_time_us = getLittleEndian(buffer_ + 4, 8);
    frame.payload = buffer_ + kHeaderSize;
    frame.payload_size = crc_at - kHeaderSize;
    if (crc32c(buffer_, crc_at) != static_cast<uint32_t>(getLittleEndian(buffer_ + crc_at, kCrcSize))) {
      error = &stats_.crc_errors;
    } else if (frame.header.version < kMinProtocolVersion) {
      error = &stats_.bad_version;
    } else if (!isKnownMessageType(type)) {
      error = &stats_.unknown_type;
    } else if (!isValidPayload(frame.header.type, frame.payload, frame.payload_size)) {
      error = &stats_.malformed;
    }
  }
  startFrame();
  if (error != nullptr) {
    ++*error;
    stats_.dropped_bytes += wire_bytes;
    return false;
  }
  ++stats_.frames;
  return true;
}

bool isKnownMessageType(uint8_t type) {
  switch (static_cast<MessageType>(type)) {
    case MessageType::hello:
    case MessageType::measurement:
    case MessageType::raw_imu:
    case MessageType::calibration_progress:
    case MessageType::calibration_result:
    case MessageType::ack:
    case MessageType::nack:
    case MessageType::fault:
    case MessageType::pong:
    case MessageType::start_calibration:
    case MessageType::cancel_calibration:
    case MessageType::set_zero:
    case MessageType::set_axis:
    case MessageType::set_config:
    case MessageType::get_info:
    case MessageType::reboot:
    case MessageType::ping:
    case MessageType::accept_calibration:
    case MessageType::discard_calibration:
      return true;
  }
  return false;
}

const char* messageTypeName(MessageType type) {
  switch (type) {
    case MessageType::hello: return "hello";
    case MessageType::measurement: return "measurement";
    case MessageType::raw_imu: return "raw_imu";
    case MessageType::calibration_progress: return "calibration_progress";
    case MessageType::calibration_result: return "calibration_result";
    case MessageType::ack: return "ack";
    case MessageType::nack: return "nack";
    case MessageType::fault: return "fault";
    case MessageType::pong: return "pong";
    case MessageType::start_calibration: return "start_calibration";
    case MessageType::cancel_calibration: return "cancel_calibration";
    case MessageType::set_zero: return "set_zero";
    case MessageType::set_axis: return "set_axis";
    case MessageType::set_config: return "set_config";
    case MessageType::get_info: return "get_info";
    case MessageType::reboot: return "reboot";
    case MessageType::ping: return "ping";
    case MessageType::accept_calibration: return "accept_calibration";
    case MessageType::discard_calibration: return "discard_calibration";
  }
  return "unknown";
}

const char* describe(CalibrationRejectionCode code) {
  switch (code) {
    case CalibrationRejectionCode::none: return "accepted";
    case CalibrationRejectionCode::positions_too_close: return "calibration positions are too close together";
    case CalibrationRejectionCode::too_few_stationary_samples: return "too few stationary samples in a position";
    case CalibrationRejectionCode::axis_too_steep: return "hinge axis too close to vertical to measure with gravity";
    case CalibrationRejectionCode::inconsistent_positions: return "positions do not lie on one rotation about an axis";
    case CalibrationRejectionCode::gyro_disagrees: return "gyroscope axis disagrees with the accelerometer axis";
    case CalibrationRejectionCode::cancelled: return "calibration cancelled";
    case CalibrationRejectionCode::too_few_positions: return "fewer than three distinct positions captured";
    case CalibrationRejectionCode::not_finished: return "calibration has not finished";
  }
  return "unknown calibration rejection code";
}

const char* describe(ResultCode code) {
  switch (code) {
    case ResultCode::ok: return "ok";
    case ResultCode::unknown_command: return "unknown command";
    case ResultCode::malformed: return "malformed command payload";
    case ResultCode::invalid_argument: return "invalid argument";
    case ResultCode::busy: return "device busy";
    case ResultCode::not_calibrated: return "no hinge axis set";
    case ResultCode::storage_error: return "settings could not be stored";
    case ResultCode::not_supported: return "not supported by this device";
    case ResultCode::needs_confirmation: return "weak calibration result: accept it explicitly (accept anyway)";
    case ResultCode::no_proposal: return "no calibration result is waiting for an answer";
  }
  return "unknown result code";
}

const char* describe(FaultCode code) {
  switch (code) {
    case FaultCode::accel_lost: return "accelerometer lost";
    case FaultCode::gyro_lost: return "gyroscope lost";
    case FaultCode::sample_overrun: return "sensor samples lost (overrun)";
    case FaultCode::output_overrun: return "output frames dropped (transmit queue full)";
    case FaultCode::watchdog_reset: return "reset by watchdog";
    case FaultCode::brownout_reset: return "reset by supply brown-out";
    case FaultCode::settings_corrupt: return "stored settings corrupt, defaults in use";
    case FaultCode::sensor_saturated: return "sensor saturated";
    case FaultCode::clock_fault: return "sample timing out of tolerance";
    case FaultCode::angle_step: return "the angle jumped while the surface was stationary";
  }
  return "unknown fault code";
}

const char* codeName(CalibrationRejectionCode code) {
  switch (code) {
    case CalibrationRejectionCode::none: return "none";
    case CalibrationRejectionCode::positions_too_close: return "positions_too_close";
    case CalibrationRejectionCode::too_few_stationary_samples: return "too_few_stationary_samples";
    case CalibrationRejectionCode::axis_too_steep: return "axis_too_steep";
    case CalibrationRejectionCode::inconsistent_positions: return "inconsistent_positions";
    case CalibrationRejectionCode::gyro_disagrees: return "gyro_disagrees";
    case CalibrationRejectionCode::cancelled: return "cancelled";
    case CalibrationRejectionCode::too_few_positions: return "too_few_positions";
    case CalibrationRejectionCode::not_finished: return "not_finished";
  }
  return nullptr;
}

const char* codeName(ResultCode code) {
  switch (code) {
    case ResultCode::ok: return "ok";
    case ResultCode::unknown_command: return "unknown_command";
    case ResultCode::malformed: return "malformed";
    case ResultCode::invalid_argument: return "invalid_argument";
    case ResultCode::busy: return "busy";
    case ResultCode::not_calibrated: return "not_calibrated";
    case ResultCode::storage_error: return "storage_error";
    case ResultCode::not_supported: return "not_supported";
    case ResultCode::needs_confirmation: return "needs_confirmation";
    case ResultCode::no_proposal: return "no_proposal";
  }
  return nullptr;
}

const char* codeName(FaultCode code) {
  switch (code) {
    case FaultCode::accel_lost: return "accel_lost";
    case FaultCode::gyro_lost: return "gyro_lost";
    case FaultCode::sample_overrun: return "sample_overrun";
    case FaultCode::output_overrun: return "output_overrun";
    case FaultCode::watchdog_reset: return "watchdog_reset";
    case FaultCode::brownout_reset: return "brownout_reset";
    case FaultCode::settings_corrupt: return "settings_corrupt";
    case FaultCode::sensor_saturated: return "sensor_saturated";
    case FaultCode::clock_fault: return "clock_fault";
    case FaultCode::angle_step: return "angle_step";
  }
  return nullptr;
}

const char* zeroSourceName(ZeroSource source) {
  switch (source) {
    case ZeroSource::unknown: return "unknown";
    case ZeroSource::calibration: return "calibration";
    case ZeroSource::remote: return "remote";
    case ZeroSource::field_tool: return "field_tool";
  }
  return "unknown";
}

const char* calibrationStateName(CalibrationState state) {
  switch (state) {
    case CalibrationState::rejected: return "rejected";
    case CalibrationState::proposed: return "proposed";
    case CalibrationState::applied: return "applied";
    case CalibrationState::discarded: return "discarded";
    case CalibrationState::expired: return "expired";
  }
  return "unknown";
}

const char* zeroActionName(ZeroAction action) {
  switch (action) {
    case ZeroAction::kept: return "kept";
    case ZeroAction::set_at_first_position: return "set_at_first_position";
  }
  return "unknown";
}

const char* calibrationWarningName(uint16_t bit) {
  namespace w = calibration_warnings;
  switch (bit) {
    case w::axis_steep: return "axis_steep";
    case w::gyro_axis_used: return "gyro_axis_used";
    case w::centre_poor: return "centre_poor";
    case w::gyro_unchecked: return "gyro_unchecked";
    case w::positions_merged: return "positions_merged";
    case w::spread_small: return "spread_small";
    case w::axis_uncertain: return "axis_uncertain";
  }
  return nullptr;
}

// The one place these sentences live: ramsctl prints them, the gateway puts them into the JSON result, the
// dashboard shows them.
const char* describeCalibrationWarning(uint16_t bit) {
  namespace w = calibration_warnings;
  switch (bit) {
    case w::axis_steep:
      return "the hinge axis is steeper than 60 degrees above the horizontal: gravity changes little as the "
             "surface turns, so angles are less accurate";
    case w::gyro_axis_used:
      return "the stops could not give an axis from gravity, so the axis comes from the gyroscope alone (about "
             "1 degree uncertain); hold three positions at least 10 degrees apart and calibrate again";
    case w::centre_poor:
      return "the stops were too close together to measure the accelerometer offset; the datasheet model is "
             "used";
    case w::gyro_unchecked:
      return "the moves between stops were too small to cross-check the axis with the gyroscope";
    case w::positions_merged:
      return "two of the stops were less than 10 degrees apart and were merged; hold positions at least 10 "
             "degrees apart";
    case w::spread_small:
      return "the stops span less than 20 degrees, so the axis is poorly defined; spread the stops over 30 "
             "degrees or more";
    case w::axis_uncertain:
      return "the predicted axis error is above 0.1 degree; hold each stop longer and spread them further "
             "apart";
  }
  return nullptr;
}

}  // namespace rams::proto
