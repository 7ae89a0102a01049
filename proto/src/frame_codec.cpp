#include "rams/proto/frame_codec.hpp"

#include "frame_assembly.hpp"
#include "rams/proto/code_names.hpp"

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
  const CodeEntry* entry = findCode(kCalibrationRejections, static_cast<unsigned>(code));
  return entry ? entry->text : "unknown calibration rejection code";
}

const char* describe(ResultCode code) {
  const CodeEntry* entry = findCode(kResultCodes, static_cast<unsigned>(code));
  return entry ? entry->text : "unknown result code";
}

const char* describe(FaultCode code) {
  const CodeEntry* entry = findCode(kFaultCodes, static_cast<unsigned>(code));
  return entry ? entry->text : "unknown fault code";
}

const char* codeName(CalibrationRejectionCode code) {
  const CodeEntry* entry = findCode(kCalibrationRejections, static_cast<unsigned>(code));
  return entry ? entry->name : nullptr;
}

const char* codeName(ResultCode code) {
  const CodeEntry* entry = findCode(kResultCodes, static_cast<unsigned>(code));
  return entry ? entry->name : nullptr;
}

const char* codeName(FaultCode code) {
  const CodeEntry* entry = findCode(kFaultCodes, static_cast<unsigned>(code));
  return entry ? entry->name : nullptr;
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
  const BitEntry* entry = findBit(kCalibrationWarnings, bit);
  return entry ? entry->name : nullptr;
}

const char* describeCalibrationWarning(uint16_t bit) {
  const BitEntry* entry = findBit(kCalibrationWarnings, bit);
  return entry ? entry->text : nullptr;
}

}  // namespace rams::proto
