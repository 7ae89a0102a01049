// Random messages of every type survive encode -> stream decode unchanged, through both APIs.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <random>

#include "rams/host/codec.hpp"

using namespace rams::proto;

namespace {

class RandomMessages {
 public:
  explicit RandomMessages(uint32_t seed) : rng_(seed) {}

  rams::host::Message make(MessageType type) {
    switch (type) {
      case MessageType::hello: {
        Hello m;
        m.serial_number = text();
        m.firmware_version = text();
        m.accel_chip_id = u8();
        m.gyro_chip_id = u8();
        m.flags = u8();
        m.sample_rate_hz = real();
        m.output_rate_hz = real();
        m.axis = vec();
        m.centre = vec();
        m.zero_reference = vec();
        m.zero_source = static_cast<ZeroSource>(u8());
        return m;
      }
      case MessageType::measurement: {
        rams::host::Measurement m;
        m.samples.resize(count(kMaxMeasurementSamples));
        for (auto& s : m.samples) s = {u32(), real(), real(), real(), u16(), u8()};
        return m;
      }
      case MessageType::raw_imu: {
        rams::host::RawImu m;
        m.samples.resize(count(kMaxRawImuSamples));
        for (auto& s : m.samples) s = {u32(), vec(), vec()};
        return m;
      }
      case MessageType::calibration_progress: return CalibrationProgress{u8(), u8(), u8()};
      case MessageType::calibration_result: {
        CalibrationResult m;
        m.accepted = u8() & 1u;
        m.reason = static_cast<CalibrationRejectionCode>(u8());
        m.positions_used = u8();
        m.warnings = u16();
        m.axis = vec();
        m.centre = vec();
        m.plane_residual_mps2 = real();
        m.spread_rad = real();
        m.elevation_rad = real();
        m.gyro_axis_angle_rad = real();
        m.axis_sigma_rad = real();
        m.state = static_cast<CalibrationState>(u8());
        m.zero_action = static_cast<ZeroAction>(u8());
        return m;
      }
      case MessageType::ack: return Ack{u16(), static_cast<MessageType>(u8()), ResultCode::ok};
      case MessageType::nack:
        return Nack{u16(), static_cast<MessageType>(u8()), static_cast<ResultCode>(1 + u8() % 255)};
      case MessageType::fault:
        return Fault{static_cast<FaultCode>(u8()), static_cast<uint8_t>(u8() & 1u), u32(), u32()};
      case MessageType::pong: return Pong{u32()};
      case MessageType::start_calibration: return StartCalibration{u8()};
      case MessageType::cancel_calibration: return CancelCalibration{};
      case MessageType::set_zero: return SetZero{static_cast<ZeroSource>(u8())};
      case MessageType::set_axis: return SetAxis{vec(), vec(), static_cast<uint8_t>(u8() & 1u)};
      case MessageType::set_config:
        return SetConfig{u8(), real(), static_cast<uint8_t>(u8() & 1u), real(), real(), real(),
                         static_cast<uint8_t>(u8() & 1u)};
      case MessageType::accept_calibration: return AcceptCalibration{u8(), static_cast<ZeroSource>(u8())};
      case MessageType::discard_calibration: return DiscardCalibration{};
      case MessageType::get_info: return GetInfo{};
      case MessageType::reboot: return Reboot{};
      case MessageType::ping: return Ping{u32()};
    }
    throw std::logic_error("unhandled type");
  }

  FrameHeader header() {
    FrameHeader h;
    h.sequence = u16();
    h.device_time_us = std::uniform_int_distribution<uint64_t>()(rng_);
    return h;
  }

 private:
  uint8_t u8() { return static_cast<uint8_t>(rng_()); }
  uint16_t u16() { return static_cast<uint16_t>(rng_()); }
  uint32_t u32() { return static_cast<uint32_t>(rng_()); }
  size_t count(size_t max) { return 1 + rng_() % max; }
  float real() {
    // Any finite bit pattern, including subnormals, negative zero and extremes.
    for (;;) {
      const uint32_t bits = u32();
      float value;
      std::memcpy(&value, &bits, sizeof value);
      if (std::isfinite(value)) return value;
    }
  }
  std::array<float, 3> vec() { return {real(), real(), real()}; }
  TextField text() {
    TextField field{};
    const size_t length = rng_() % (kTextFieldSize + 1);
    for (size_t i = 0; i < length; ++i) field[i] = static_cast<char>(0x20 + rng_() % 95);
    return field;
  }
  std::mt19937 rng_;
};

std::vector<MessageType> allTypes() {
  std::vector<MessageType> types;
  for (unsigned t = 0; t < 256; ++t) {
    if (isKnownMessageType(static_cast<uint8_t>(t))) types.push_back(static_cast<MessageType>(t));
  }
  return types;
}

bool bitwiseEqual(const rams::host::Message& a, const rams::host::Message& b) {
  // Floats compared as values would call -0 == +0 equal; the wire must keep the exact bits.
  const auto ha = rams::host::encodeFrame(FrameHeader{}, a);
  const auto hb = rams::host::encodeFrame(FrameHeader{}, b);
  return ha == hb;
}

}  // namespace

TEST(RoundTrip, EveryTypeManyRandomMessages) {
  RandomMessages random(20261213);
  const auto types = allTypes();
  ASSERT_EQ(types.size(), 19u);
  for (int round = 0; round < 200; ++round) {
    for (MessageType type : types) {
      const FrameHeader header = random.header();
      const rams::host::Message message = random.make(type);
      const std::vector<uint8_t> bytes = rams::host::encodeFrame(header, message);
      ASSERT_LE(bytes.size(), kMaxFrameSize);
      rams::host::StreamDecoder decoder;
      const auto frames = decoder.feed(bytes);
      ASSERT_EQ(frames.size(), 1u) << messageTypeName(type) << " round " << round;
      EXPECT_EQ(frames[0].header.type, type);
      EXPECT_EQ(frames[0].header.sequence, header.sequence);
      EXPECT_EQ(frames[0].header.device_time_us, header.device_time_us);
      EXPECT_TRUE(bitwiseEqual(frames[0].message, message)) << messageTypeName(type);
    }
  }
}

TEST(RoundTrip, FixedApiFullBatches) {
  Measurement m;
  m.count = kMaxMeasurementSamples;
  for (size_t i = 0; i < m.count; ++i) m.samples[i] = {static_cast<uint32_t>(i * 1000), 0.01f * i, 1e-4f, 0, 1, 1};
  uint8_t wire[kMaxFrameSize];
  const size_t size = encodeFrame(FrameHeader{}, m, wire, sizeof wire);
  ASSERT_GT(size, 0u);
  FrameDecoder decoder;
  int delivered = 0;
  decoder.feed(wire, size, [&](const DecodedFrame& frame) {
    Measurement back;
    ASSERT_TRUE(decodePayload(frame, back));
    EXPECT_EQ(back, m);
    RawImu wrong_type;
    EXPECT_FALSE(decodePayload(frame, wrong_type));
    ++delivered;
  });
  EXPECT_EQ(delivered, 1);

  RawImu raw;
  raw.count = kMaxRawImuSamples;
  const size_t raw_size = encodeFrame(FrameHeader{}, raw, wire, sizeof wire);
  EXPECT_GT(raw_size, 0u);
  EXPECT_LE(raw_size, kMaxFrameSize);
}

TEST(RoundTrip, EncoderRefusesWhatDecodersWouldDrop) {
  uint8_t wire[kMaxFrameSize];
  Measurement empty;
  EXPECT_EQ(encodeFrame(FrameHeader{}, empty, wire, sizeof wire), 0u);
  Measurement nan;
  nan.count = 1;
  nan.samples[0].angle_rad = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(encodeFrame(FrameHeader{}, nan, wire, sizeof wire), 0u);
  SetAxis inf;
  inf.axis[2] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(encodeFrame(FrameHeader{}, inf, wire, sizeof wire), 0u);
  Hello bad_text;
  bad_text.serial_number[0] = '\n';
  EXPECT_EQ(encodeFrame(FrameHeader{}, bad_text, wire, sizeof wire), 0u);
  Hello gap_text;
  gap_text.serial_number[1] = 'A';  // NUL before a character is not padding
  EXPECT_EQ(encodeFrame(FrameHeader{}, gap_text, wire, sizeof wire), 0u);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Nack{1, MessageType::ping, ResultCode::ok}, wire, sizeof wire), 0u);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Ack{1, MessageType::ping, ResultCode::busy}, wire, sizeof wire), 0u);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Reboot{0x12345678}, wire, sizeof wire), 0u);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Fault{FaultCode::gyro_lost, 2, 0, 0}, wire, sizeof wire), 0u);
}

TEST(RoundTrip, EncoderRespectsCapacityExactly) {
  uint8_t wire[kMaxFrameSize];
  const size_t size = encodeFrame(FrameHeader{}, Ping{7}, wire, sizeof wire);
  ASSERT_GT(size, 0u);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Ping{7}, wire, size), size);
  EXPECT_EQ(encodeFrame(FrameHeader{}, Ping{7}, wire, size - 1), 0u);
}

TEST(RoundTrip, HeaderTypeComesFromTheMessage) {
  FrameHeader header;
  header.type = MessageType::reboot;
  const auto frames = rams::host::StreamDecoder().feed(rams::host::encodeFrame(header, Ping{1}));
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].header.type, MessageType::ping);
}

TEST(RoundTrip, RelayedPayloadsKeepTheirBytes) {
  // encodeFrameFromPayload carries a payload as is (e.g. a relay); over-long payloads are refused.
  std::vector<uint8_t> payload(kMaxPayloadSize, 0x5A);
  FrameHeader header;
  header.type = MessageType::ping;
  uint8_t wire[kMaxFrameSize];
  EXPECT_EQ(encodeFrameFromPayload(header, payload.data(), payload.size() + 1, wire, sizeof wire), 0u);
  const size_t size = encodeFrameFromPayload(header, payload.data(), 4, wire, sizeof wire);
  ASSERT_GT(size, 0u);
  FrameDecoder decoder;
  decoder.feed(wire, size, [&](const DecodedFrame& frame) {
    EXPECT_EQ(frame.payload_size, 4u);
    Ping ping;
    ASSERT_TRUE(decodePayload(frame, ping));
    EXPECT_EQ(ping.nonce, 0x5A5A5A5Au);
  });
  EXPECT_EQ(decoder.stats().frames, 1u);
}

// A payload from an older sender ends before the appended fields: it still decodes, with their defaults.
template <class Message> Message decodeTruncated(const Message& message, size_t v1_size) {
  uint8_t payload[kMaxPayloadSize];
  const size_t full = encodePayload(message, payload, sizeof payload);
  EXPECT_GT(full, v1_size);
  Message decoded{};
  EXPECT_TRUE(decodePayload(payload, v1_size, decoded)) << messageTypeName(Message::kType);
  // A payload cut inside an appended field is malformed, not silently defaulted.
  Message partial{};
  if (full - v1_size > 1) {
    EXPECT_FALSE(decodePayload(payload, v1_size + 1, partial));
  }
  return decoded;
}

TEST(RoundTrip, Version1PayloadsDecodeWithDefaultsForAppendedFields) {
  Hello hello;
  hello.zero_source = ZeroSource::field_tool;
  EXPECT_EQ(decodeTruncated(hello, 79).zero_source, ZeroSource::unknown);
  CalibrationResult result;
  result.accepted = 1;
  result.state = CalibrationState::applied;
  result.zero_action = ZeroAction::set_at_first_position;
  const CalibrationResult old_result = decodeTruncated(result, 49);
  EXPECT_EQ(old_result.state, CalibrationState::rejected);
  EXPECT_EQ(old_result.zero_action, ZeroAction::kept);
  EXPECT_EQ(decodeTruncated(SetZero{ZeroSource::remote}, 0).source, ZeroSource::unknown);
  EXPECT_EQ(decodeTruncated(SetAxis{{1, 0, 0}, {0, 0, 0}, 1}, 24).invert, 0);
  SetConfig config;
  config.invert = 1;
  EXPECT_EQ(decodeTruncated(config, 18).invert, 0);
}

TEST(RoundTrip, WeakCalibrationWarningsAllHaveNamesAndAdvice) {
  for (int i = 0; i < calibration_warnings::kCount; ++i) {
    const auto bit = static_cast<uint16_t>(1u << i);
    ASSERT_NE(calibrationWarningName(bit), nullptr) << i;
    ASSERT_NE(describeCalibrationWarning(bit), nullptr) << i;
  }
  EXPECT_EQ(calibrationWarningName(1u << calibration_warnings::kCount), nullptr);
  EXPECT_TRUE(isWeakCalibration(calibration_warnings::positions_merged));
  EXPECT_FALSE(isWeakCalibration(calibration_warnings::gyro_unchecked | calibration_warnings::centre_poor));
}
