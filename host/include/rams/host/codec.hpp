// Host-side wrapper of the binary device codec: one std::variant for every message, std::vector batches,
// exceptions for programming errors. For the gateway, ramsctl and the simulated device; not for firmware.
#pragma once

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "rams/proto/device_messages.hpp"
#include "rams/proto/frame_codec.hpp"

namespace rams::host {

// Batches of any length; encodeFrames() splits them into frames of at most kMax*Samples.
struct Measurement {
  static constexpr proto::MessageType kType = proto::MessageType::measurement;
  std::vector<proto::MeasurementSample> samples;  // time_offset_us relative to the frame header's device_time_us
  bool operator==(const Measurement&) const = default;
};
struct RawImu {
  static constexpr proto::MessageType kType = proto::MessageType::raw_imu;
  std::vector<proto::RawImuSample> samples;       // time_offset_us relative to the frame header's device_time_us
  bool operator==(const RawImu&) const = default;
};

using Message = std::variant<proto::Hello, Measurement, RawImu, proto::CalibrationProgress, proto::CalibrationResult, proto::Ack, proto::Nack, proto::Fault,
                             proto::Pong, proto::StartCalibration, proto::CancelCalibration, proto::SetZero, proto::SetAxis, proto::SetConfig, proto::GetInfo, proto::Reboot,
                             proto::Ping, proto::AcceptCalibration, proto::DiscardCalibration>;

struct Frame {
  proto::FrameHeader header;   // header.type always matches the message
  Message message;
};

proto::MessageType typeOf(const Message& message);

// One delimited frame. Throws std::invalid_argument naming the problem if the message is invalid (see
// encodePayload) or a batch holds more samples than one frame carries.
std::vector<uint8_t> encodeFrame(const proto::FrameHeader& header, const Message& message);

// Appends one or more frames to out: a batch longer than one frame is split, each further frame taking
// sequence + 1 and the device time of its first sample (offsets rebased). Returns the next unused sequence.
// Throws std::invalid_argument as encodeFrame().
uint16_t encodeFrames(const proto::FrameHeader& first, const Message& message, std::vector<uint8_t>& out);

// Decodes a frame's payload into the variant (proto::DecodedFrame comes from FrameDecoder; its payload was checked).
Frame toFrame(const proto::DecodedFrame& frame);

// Incremental stream decoder; stats() as FrameDecoder.
class StreamDecoder {
 public:
  void feed(std::span<const uint8_t> bytes, const std::function<void(const Frame&)>& onFrame);
  std::vector<Frame> feed(std::span<const uint8_t> bytes);
  void reset() { decoder_.reset(); }
  const proto::DecoderStats& stats() const { return decoder_.stats(); }

 private:
  proto::FrameDecoder decoder_;
};

// Text helpers for logs and ramsctl.
std::string toString(const proto::TextField& text);       // up to the first NUL
proto::TextField toTextField(std::string_view text);      // throws std::invalid_argument if > 16 chars or not printable
std::string describe(const Frame& frame);          // one line, e.g. "seq 7 t 1000000us measurement n=4 ..."

}  // namespace rams::host
