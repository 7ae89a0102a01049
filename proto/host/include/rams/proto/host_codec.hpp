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

namespace rams::proto::host {

// Batches of any length; encodeFrames() splits them into frames of at most kMax*Samples.
struct Measurement {
  static constexpr MessageType kType = MessageType::measurement;
  std::vector<MeasurementSample> samples;  // time_offset_us relative to the frame header's device_time_us
  bool operator==(const Measurement&) const = default;
};
struct RawImu {
  static constexpr MessageType kType = MessageType::raw_imu;
  std::vector<RawImuSample> samples;       // time_offset_us relative to the frame header's device_time_us
  bool operator==(const RawImu&) const = default;
};

using Message = std::variant<Hello, Measurement, RawImu, CalibrationProgress, CalibrationResult, Ack, Nack, Fault,
                             Pong, StartCalibration, CancelCalibration, SetZero, SetAxis, SetConfig, GetInfo, Reboot,
                             Ping, AcceptCalibration, DiscardCalibration>;

struct Frame {
  FrameHeader header;   // header.type always matches the message
  Message message;
};

MessageType typeOf(const Message& message);

// One delimited frame. Throws std::invalid_argument naming the problem if the message is invalid (see
// encodePayload) or a batch holds more samples than one frame carries.
std::vector<uint8_t> encodeFrame(const FrameHeader& header, const Message& message);

// Appends one or more frames to out: a batch longer than one frame is split, each further frame taking
// sequence + 1 and the device time of its first sample (offsets rebased). Returns the next unused sequence.
// Throws std::invalid_argument as encodeFrame().
uint16_t encodeFrames(const FrameHeader& first, const Message& message, std::vector<uint8_t>& out);

// Decodes a frame's payload into the variant (DecodedFrame comes from FrameDecoder; its payload was checked).
Frame toFrame(const DecodedFrame& frame);

// Incremental stream decoder; stats() as FrameDecoder.
class StreamDecoder {
 public:
  void feed(std::span<const uint8_t> bytes, const std::function<void(const Frame&)>& onFrame);
  std::vector<Frame> feed(std::span<const uint8_t> bytes);
  void reset() { decoder_.reset(); }
  const DecoderStats& stats() const { return decoder_.stats(); }

 private:
  FrameDecoder decoder_;
};

// Text helpers for logs and ramsctl.
std::string toString(const TextField& text);       // up to the first NUL
TextField toTextField(std::string_view text);      // throws std::invalid_argument if > 16 chars or not printable
std::string describe(const Frame& frame);          // one line, e.g. "seq 7 t 1000000us measurement n=4 ..."

}  // namespace rams::proto::host
