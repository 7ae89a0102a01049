#include "rams/host/codec.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

namespace rams::host {
namespace {

template <class Fixed, class Sample>
Fixed toFixed(std::span<const Sample> samples) {
  Fixed fixed{};
  fixed.count = static_cast<uint8_t>(samples.size());
  std::copy(samples.begin(), samples.end(), fixed.samples.begin());
  return fixed;
}

template <class Message>
std::vector<uint8_t> encodeFixed(const proto::FrameHeader& header, const Message& message) {
  std::vector<uint8_t> bytes(proto::kMaxFrameSize);
  const size_t size = proto::encodeFrame(header, message, bytes.data(), bytes.size());
  if (size == 0) {
    throw std::invalid_argument(std::string("cannot encode ") + messageTypeName(Message::kType) +
                                ": a field is out of range (non-finite float, text not printable ASCII, "
                                "bad count, ok in a nack or not in an ack, wrong reboot magic)");
  }
  bytes.resize(size);
  return bytes;
}

template <class Fixed, class Sample>
std::vector<uint8_t> encodeBatch(const proto::FrameHeader& header, const std::vector<Sample>& samples, size_t max) {
  if (samples.empty() || samples.size() > max) {
    throw std::invalid_argument(std::string(messageTypeName(Fixed::kType)) + " needs 1.." + std::to_string(max) +
                                " samples per frame, got " + std::to_string(samples.size()) +
                                " (use encodeFrames to split)");
  }
  return encodeFixed(header, toFixed<Fixed>(std::span<const Sample>(samples)));
}

template <class Fixed, class Sample>
uint16_t appendBatch(proto::FrameHeader header, const std::vector<Sample>& samples, size_t max, std::vector<uint8_t>& out) {
  if (samples.empty()) throw std::invalid_argument(std::string(messageTypeName(Fixed::kType)) + " has no samples");
  for (size_t start = 0; start < samples.size(); start += max) {
    const size_t n = std::min(max, samples.size() - start);
    std::vector<Sample> chunk(samples.begin() + static_cast<std::ptrdiff_t>(start),
                              samples.begin() + static_cast<std::ptrdiff_t>(start + n));
    const uint32_t rebase = chunk.front().time_offset_us;
    for (Sample& sample : chunk) sample.time_offset_us -= rebase;
    proto::FrameHeader chunk_header = header;
    chunk_header.device_time_us += rebase;
    const std::vector<uint8_t> frame = encodeBatch<Fixed>(chunk_header, chunk, max);
    out.insert(out.end(), frame.begin(), frame.end());
    ++header.sequence;
  }
  return header.sequence;
}

template <class Fixed>
auto toVector(const Fixed& fixed) {
  return std::vector(fixed.samples.begin(), fixed.samples.begin() + fixed.count);
}

}  // namespace

proto::MessageType typeOf(const Message& message) {
  return std::visit([](const auto& m) { return std::decay_t<decltype(m)>::kType; }, message);
}

std::vector<uint8_t> encodeFrame(const proto::FrameHeader& header, const Message& message) {
  return std::visit(
      [&](const auto& m) -> std::vector<uint8_t> {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, Measurement>) {
          return encodeBatch<proto::Measurement>(header, m.samples, proto::kMaxMeasurementSamples);
        } else if constexpr (std::is_same_v<M, RawImu>) {
          return encodeBatch<proto::RawImu>(header, m.samples, proto::kMaxRawImuSamples);
        } else {
          return encodeFixed(header, m);
        }
      },
      message);
}

uint16_t encodeFrames(const proto::FrameHeader& first, const Message& message, std::vector<uint8_t>& out) {
  if (const auto* batch = std::get_if<Measurement>(&message)) {
    return appendBatch<proto::Measurement>(first, batch->samples, proto::kMaxMeasurementSamples, out);
  }
  if (const auto* batch = std::get_if<RawImu>(&message)) {
    return appendBatch<proto::RawImu>(first, batch->samples, proto::kMaxRawImuSamples, out);
  }
  const std::vector<uint8_t> frame = encodeFrame(first, message);
  out.insert(out.end(), frame.begin(), frame.end());
  return static_cast<uint16_t>(first.sequence + 1);
}

Frame toFrame(const proto::DecodedFrame& decoded) {
  Frame frame{decoded.header, proto::Ping{}};
  bool ok = false;
  switch (decoded.header.type) {
    case proto::MessageType::measurement: {
      proto::Measurement fixed;
      ok = proto::decodePayload(decoded, fixed);
      frame.message = Measurement{toVector(fixed)};
      break;
    }
    case proto::MessageType::raw_imu: {
      proto::RawImu fixed;
      ok = proto::decodePayload(decoded, fixed);
      frame.message = RawImu{toVector(fixed)};
      break;
    }
#define RAMS_PROTO_HOST_CASE(M)              \
  case M::kType: {                           \
    M message;                               \
    ok = proto::decodePayload(decoded, message);    \
    frame.message = message;                 \
    break;                                   \
  }
      RAMS_PROTO_HOST_CASE(proto::Hello)
      RAMS_PROTO_HOST_CASE(proto::CalibrationProgress)
      RAMS_PROTO_HOST_CASE(proto::CalibrationResult)
      RAMS_PROTO_HOST_CASE(proto::Ack)
      RAMS_PROTO_HOST_CASE(proto::Nack)
      RAMS_PROTO_HOST_CASE(proto::Fault)
      RAMS_PROTO_HOST_CASE(proto::Pong)
      RAMS_PROTO_HOST_CASE(proto::StartCalibration)
      RAMS_PROTO_HOST_CASE(proto::CancelCalibration)
      RAMS_PROTO_HOST_CASE(proto::SetZero)
      RAMS_PROTO_HOST_CASE(proto::SetAxis)
      RAMS_PROTO_HOST_CASE(proto::SetConfig)
      RAMS_PROTO_HOST_CASE(proto::GetInfo)
      RAMS_PROTO_HOST_CASE(proto::Reboot)
      RAMS_PROTO_HOST_CASE(proto::Ping)
      RAMS_PROTO_HOST_CASE(proto::AcceptCalibration)
      RAMS_PROTO_HOST_CASE(proto::DiscardCalibration)
#undef RAMS_PROTO_HOST_CASE
  }
  if (!ok) {
    throw std::invalid_argument(std::string("frame payload does not parse as ") +
                                messageTypeName(decoded.header.type));
  }
  return frame;
}

void StreamDecoder::feed(std::span<const uint8_t> bytes, const std::function<void(const Frame&)>& onFrame) {
  decoder_.feed(bytes.data(), bytes.size(), [&](const proto::DecodedFrame& decoded) { onFrame(toFrame(decoded)); });
}

std::vector<Frame> StreamDecoder::feed(std::span<const uint8_t> bytes) {
  std::vector<Frame> frames;
  feed(bytes, [&](const Frame& frame) { frames.push_back(frame); });
  return frames;
}

std::string toString(const proto::TextField& text) {
  const auto end = std::find(text.begin(), text.end(), '\0');
  return std::string(text.begin(), end);
}

proto::TextField toTextField(std::string_view text) {
  if (text.size() > proto::kTextFieldSize) {
    throw std::invalid_argument("text field '" + std::string(text) + "' is longer than " +
                                std::to_string(proto::kTextFieldSize) + " characters");
  }
  proto::TextField field{};
  for (size_t i = 0; i < text.size(); ++i) {
    if (text[i] < 0x20 || text[i] > 0x7E) {
      throw std::invalid_argument("text field '" + std::string(text) + "' has a non-printable character");
    }
    field[i] = text[i];
  }
  return field;
}

std::string describe(const Frame& frame) {
  std::ostringstream line;
  line << "seq " << frame.header.sequence << " t " << frame.header.device_time_us << "us v"
       << int{frame.header.version} << ' ' << messageTypeName(typeOf(frame.message));
  std::visit(
      [&](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        if constexpr (std::is_same_v<M, Measurement> || std::is_same_v<M, RawImu>) {
          line << " n=" << m.samples.size();
        } else if constexpr (std::is_same_v<M, proto::Hello>) {
          line << " serial=" << toString(m.serial_number) << " firmware=" << toString(m.firmware_version);
        } else if constexpr (std::is_same_v<M, proto::Ack> || std::is_same_v<M, proto::Nack>) {
          line << " command_seq=" << m.command_sequence << " command=" << messageTypeName(m.command_type)
               << " result=" << proto::describe(m.result);
        } else if constexpr (std::is_same_v<M, proto::Fault>) {
          line << ' ' << proto::describe(m.code) << (m.active ? " raised" : " cleared") << " count=" << m.count;
        } else if constexpr (std::is_same_v<M, proto::CalibrationResult>) {
          line << (m.accepted ? " accepted" : " rejected: ") << (m.accepted ? "" : proto::describe(m.reason));
        } else if constexpr (std::is_same_v<M, proto::CalibrationProgress>) {
          line << ' ' << int{m.positions_captured} << '/' << int{m.positions_needed};
        }
      },
      frame.message);
  return line.str();
}

}  // namespace rams::host
