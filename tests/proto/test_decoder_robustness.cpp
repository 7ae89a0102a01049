// Hostile byte streams: garbage, bit flips, truncation, oversize, empty frames, 1-byte feeds, future versions.
// Every counter of DecoderStats is checked exactly.
#include <gtest/gtest.h>

#include <random>

#include "rams/host/codec.hpp"

using namespace rams::proto;

namespace {

std::vector<uint8_t> frameOf(const rams::host::Message& message, uint16_t sequence = 1) {
  FrameHeader header;
  header.sequence = sequence;
  header.device_time_us = 1000u * sequence;
  return rams::host::encodeFrame(header, message);
}

rams::host::Measurement sampleBatch() {
  rams::host::Measurement m;
  for (uint32_t i = 0; i < 4; ++i) m.samples.push_back({i * 10000, 0.25f * i, 1e-4f, 0, 1, 0});
  return m;
}

// A raw (unstuffed) frame with any header and payload bytes, CRC made valid, COBS stuffed and delimited.
std::vector<uint8_t> customFrame(uint8_t version, uint8_t type, const std::vector<uint8_t>& payload,
                                 uint32_t crc_error = 0) {
  std::vector<uint8_t> raw = {version, type, 0x05, 0x00, 0, 0, 0, 0, 0, 0, 0, 0};
  raw.insert(raw.end(), payload.begin(), payload.end());
  const uint32_t crc = crc32c(raw.data(), raw.size()) ^ crc_error;
  for (int i = 0; i < 4; ++i) raw.push_back(static_cast<uint8_t>(crc >> (8 * i)));
  std::vector<uint8_t> wire(cobsMaxEncodedSize(raw.size()) + 1);
  const size_t n = cobsEncode(raw.data(), raw.size(), wire.data(), wire.size());
  wire.resize(n);
  wire.push_back(0);
  return wire;
}

struct Collected {
  std::vector<rams::host::Frame> frames;
  DecoderStats stats;
};

Collected decodeAll(const std::vector<uint8_t>& stream, size_t chunk = 0) {
  rams::host::StreamDecoder decoder;
  Collected out;
  if (chunk == 0) chunk = stream.size() ? stream.size() : 1;
  for (size_t at = 0; at < stream.size(); at += chunk) {
    const size_t n = std::min(chunk, stream.size() - at);
    for (auto& frame : decoder.feed(std::span(stream).subspan(at, n))) out.frames.push_back(frame);
  }
  out.stats = decoder.stats();
  return out;
}

void append(std::vector<uint8_t>& to, const std::vector<uint8_t>& bytes) { to.insert(to.end(), bytes.begin(), bytes.end()); }

uint64_t errorSum(const DecoderStats& s) {
  return s.crc_errors + s.oversize + s.unknown_type + s.malformed + s.bad_version + s.cobs_errors + s.runts;
}

}  // namespace

TEST(Decoder, ResynchronisesAfterGarbage) {
  std::mt19937 rng(3);
  std::vector<uint8_t> garbage(1000);
  for (auto& b : garbage) b = static_cast<uint8_t>(1 + rng() % 255);  // no delimiter inside
  std::vector<uint8_t> stream = garbage;                              // becomes one oversize "frame"
  append(stream, {0x00});
  append(stream, frameOf(Ping{1}, 1));
  append(stream, {0x13, 0x37, 0x42});  // short garbage glued to the next frame: that frame is lost
  append(stream, frameOf(Ping{2}, 2));
  append(stream, frameOf(Ping{3}, 3));
  const Collected got = decodeAll(stream);
  ASSERT_EQ(got.frames.size(), 2u);
  EXPECT_EQ(std::get<Ping>(got.frames[0].message).nonce, 1u);
  EXPECT_EQ(std::get<Ping>(got.frames[1].message).nonce, 3u);
  EXPECT_EQ(got.stats.frames, 2u);
  EXPECT_EQ(got.stats.oversize, 1u);
  EXPECT_EQ(got.stats.dropped_bytes, 1000u + 3u + (frameOf(Ping{2}, 2).size() - 1));
  EXPECT_EQ(errorSum(got.stats), 2u);
}

TEST(Decoder, RandomGarbageNeverYieldsFrames) {
  std::mt19937 rng(11);
  std::vector<uint8_t> noise(200000);
  for (auto& b : noise) b = static_cast<uint8_t>(rng() % 8 == 0 ? 0 : rng());
  const Collected got = decodeAll(noise, 97);
  EXPECT_EQ(got.stats.frames, 0u);  // 2^-32 per candidate: practically never
  uint64_t non_delimiters = 0;
  for (uint8_t b : noise) non_delimiters += b != 0;
  // The last partial frame (after the final delimiter) is still pending, not yet dropped.
  size_t pending = 0;
  for (size_t i = noise.size(); i > 0 && noise[i - 1] != 0; --i) ++pending;
  EXPECT_EQ(got.stats.dropped_bytes, non_delimiters - pending);
}

TEST(Decoder, EverySingleBitFlipInTheFrameIsCaughtByTheCrc) {
  rams::host::Measurement m = sampleBatch();
  FrameHeader header;
  header.sequence = 9;
  uint8_t payload[kMaxPayloadSize];
  rams::proto::Measurement fixed{};
  fixed.count = static_cast<uint8_t>(m.samples.size());
  std::copy(m.samples.begin(), m.samples.end(), fixed.samples.begin());
  const size_t payload_size = encodePayload(fixed, payload, sizeof payload);
  ASSERT_NE(payload_size, kInvalidSize);
  std::vector<uint8_t> raw = {1, static_cast<uint8_t>(MessageType::measurement), 9, 0, 0, 0, 0, 0, 0, 0, 0, 0};
  raw.insert(raw.end(), payload, payload + payload_size);
  const uint32_t crc = crc32c(raw.data(), raw.size());
  for (int i = 0; i < 4; ++i) raw.push_back(static_cast<uint8_t>(crc >> (8 * i)));
  for (size_t bit = 0; bit < raw.size() * 8; ++bit) {
    std::vector<uint8_t> flipped = raw;
    flipped[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    std::vector<uint8_t> wire(kMaxFrameSize);
    wire.resize(cobsEncode(flipped.data(), flipped.size(), wire.data(), wire.size()));
    wire.push_back(0);
    const Collected got = decodeAll(wire);
    EXPECT_EQ(got.stats.frames, 0u) << "bit " << bit;
    EXPECT_EQ(got.stats.crc_errors, 1u) << "bit " << bit;
    EXPECT_EQ(got.stats.dropped_bytes, wire.size() - 1) << "bit " << bit;
  }
}

TEST(Decoder, BitFlipsOnTheWireNeverDeliverAWrongFrame) {
  const std::vector<uint8_t> original = frameOf(sampleBatch(), 5);
  for (size_t bit = 0; bit < (original.size() - 1) * 8; ++bit) {
    std::vector<uint8_t> wire = original;
    wire[bit / 8] ^= static_cast<uint8_t>(1u << (bit % 8));
    append(wire, frameOf(Ping{77}, 6));  // the link must recover for the next frame
    const Collected got = decodeAll(wire);
    ASSERT_GE(got.frames.size(), 1u) << "bit " << bit;
    EXPECT_EQ(std::get<Ping>(got.frames.back().message).nonce, 77u) << "bit " << bit;
    EXPECT_EQ(got.frames.size(), 1u) << "bit " << bit;  // the damaged frame is never delivered
    EXPECT_GE(errorSum(got.stats), 1u) << "bit " << bit;
  }
}

TEST(Decoder, TruncatedFramesAreDroppedAndTheNextOneSurvives) {
  const std::vector<uint8_t> full = frameOf(sampleBatch(), 5);
  for (size_t keep = 1; keep + 1 < full.size(); ++keep) {
    std::vector<uint8_t> stream(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(keep));
    stream.push_back(0);  // the sender died mid-frame, then restarted with a delimiter
    append(stream, frameOf(Ping{9}, 6));
    const Collected got = decodeAll(stream);
    ASSERT_EQ(got.frames.size(), 1u) << "kept " << keep;
    EXPECT_EQ(got.stats.dropped_bytes, keep);
    EXPECT_EQ(errorSum(got.stats), 1u);
    EXPECT_EQ(got.stats.crc_errors + got.stats.cobs_errors + got.stats.runts, 1u) << "kept " << keep;
  }
}

TEST(Decoder, OversizeFramesAreCountedAndSkipped) {
  std::vector<uint8_t> stream(kMaxFrameSize + 50, 0x01);  // valid COBS (every byte a code 1 = a zero) but too long
  stream.push_back(0);
  append(stream, frameOf(Ping{4}));
  const Collected got = decodeAll(stream, 7);
  ASSERT_EQ(got.frames.size(), 1u);
  EXPECT_EQ(got.stats.oversize, 1u);
  EXPECT_EQ(got.stats.dropped_bytes, kMaxFrameSize + 50);
  EXPECT_EQ(errorSum(got.stats), 1u);
}

TEST(Decoder, LargestPayloadFitsOneByteMoreDoesNot) {
  std::vector<uint8_t> stream = customFrame(1, 0x30, std::vector<uint8_t>(kMaxPayloadSize, 0xAA));
  EXPECT_LE(stream.size(), kMaxFrameSize);
  append(stream, customFrame(1, 0x30, std::vector<uint8_t>(kMaxPayloadSize + 1, 0xAA)));
  const Collected got = decodeAll(stream);
  EXPECT_EQ(got.stats.unknown_type, 1u);  // the largest frame got through COBS and CRC to the type check
  EXPECT_EQ(got.stats.oversize, 1u);
}

TEST(Decoder, EmptyFramesAreIgnoredAndShortOnesAreRunts) {
  std::vector<uint8_t> stream = {0x00, 0x00, 0x00};
  append(stream, frameOf(SetZero{}));  // zero-length payload is a valid frame
  append(stream, {0x00, 0x00});
  append(stream, {0x01, 0x00});              // one zero byte: runt
  append(stream, {0x04, 0x01, 0x02, 0x03, 0x00});  // 3 bytes: runt
  const Collected got = decodeAll(stream);
  ASSERT_EQ(got.frames.size(), 1u);
  EXPECT_TRUE(std::holds_alternative<SetZero>(got.frames[0].message));
  EXPECT_EQ(got.stats.runts, 2u);
  EXPECT_EQ(got.stats.dropped_bytes, 1u + 4u);
  EXPECT_EQ(errorSum(got.stats), 2u);
}

TEST(Decoder, CobsBlockCutShortIsACobsError) {
  std::vector<uint8_t> stream = {0x20, 0x01, 0x02, 0x03, 0x00};  // code promises 31 bytes, 3 follow
  const Collected got = decodeAll(stream);
  EXPECT_EQ(got.stats.cobs_errors, 1u);
  EXPECT_EQ(got.stats.dropped_bytes, 4u);
}

TEST(Decoder, OneByteFeedsGiveTheSameResult) {
  std::vector<uint8_t> stream;
  append(stream, frameOf(sampleBatch(), 1));
  append(stream, {0x55, 0x66, 0x00});
  append(stream, frameOf(Ping{2}, 2));
  append(stream, frameOf(Hello{}, 3));
  append(stream, frameOf(Fault{FaultCode::watchdog_reset, 1, 1, 0}, 4));
  const Collected whole = decodeAll(stream);
  const Collected bytewise = decodeAll(stream, 1);
  ASSERT_EQ(whole.frames.size(), 4u);
  ASSERT_EQ(bytewise.frames.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(whole.frames[i].message == bytewise.frames[i].message);
    EXPECT_EQ(whole.frames[i].header.sequence, bytewise.frames[i].header.sequence);
  }
  EXPECT_EQ(bytewise.stats.crc_errors, whole.stats.crc_errors);
  EXPECT_EQ(bytewise.stats.dropped_bytes, 2u);
}

TEST(Decoder, StatisticsAreExact) {
  std::vector<uint8_t> stream;
  size_t expected_dropped = 0;
  auto drop = [&](const std::vector<uint8_t>& frame) {
    append(stream, frame);
    expected_dropped += frame.size() - 1;
  };
  for (uint16_t i = 0; i < 10; ++i) append(stream, frameOf(sampleBatch(), i));
  drop(customFrame(1, static_cast<uint8_t>(MessageType::ping), {1, 2, 3, 4}, 0x00000001));
  drop(customFrame(1, static_cast<uint8_t>(MessageType::ping), {1, 2, 3, 4}, 0x80000000));
  drop(customFrame(1, 0x3F, {1, 2, 3}));  // unknown types
  drop(customFrame(1, 0x80, {}));
  drop(customFrame(1, 0x00, {}));
  drop(customFrame(0, static_cast<uint8_t>(MessageType::ping), {1, 2, 3, 4}));  // version 0
  drop(customFrame(1, static_cast<uint8_t>(MessageType::ping), {1, 2, 3}));     // too short
  drop(customFrame(1, static_cast<uint8_t>(MessageType::measurement), {9, 19}));  // count above 8
  drop({0x7F, 0x01, 0x00});                                                       // COBS cut short
  drop({0x03, 0x01, 0x02, 0x00});                                                 // runt
  std::vector<uint8_t> oversize(400, 0x22);
  oversize.push_back(0);
  drop(oversize);
  for (uint16_t i = 0; i < 5; ++i) append(stream, frameOf(Pong{i}, i));
  append(stream, {0x00, 0x00});

  const Collected got = decodeAll(stream, 13);
  EXPECT_EQ(got.frames.size(), 15u);
  const DecoderStats& s = got.stats;
  EXPECT_EQ(s.frames, 15u);
  EXPECT_EQ(s.crc_errors, 2u);
  EXPECT_EQ(s.unknown_type, 3u);
  EXPECT_EQ(s.bad_version, 1u);
  EXPECT_EQ(s.malformed, 2u);
  EXPECT_EQ(s.cobs_errors, 1u);
  EXPECT_EQ(s.runts, 1u);
  EXPECT_EQ(s.oversize, 1u);
  EXPECT_EQ(s.dropped_bytes, expected_dropped);
}

TEST(Decoder, ResetDropsThePartialFrame) {
  const std::vector<uint8_t> frame = frameOf(Ping{5});
  rams::host::StreamDecoder decoder;
  decoder.feed(std::span(frame).first(6));
  decoder.reset();
  const auto frames = decoder.feed(frame);
  EXPECT_EQ(frames.size(), 1u);
  EXPECT_EQ(decoder.stats().dropped_bytes, 6u);
}

// A v2 sender appends fields at the end of the payload and of each batch element; a v1 decoder keeps working.
TEST(Versioning, NewerSenderWithLongerPayloadsIsUnderstood) {
  std::vector<uint8_t> payload = {2, 23};  // count 2, element size 23 (19 known + 4 new bytes)
  const rams::host::Measurement expected = [] {
    rams::host::Measurement m;
    m.samples.push_back({100, 0.5f, 0.01f, 0.002f, 0x0102, 1});
    m.samples.push_back({200, -0.5f, 0.02f, -0.002f, 0x0304, 0});
    return m;
  }();
  for (const MeasurementSample& s : expected.samples) {
    rams::proto::Measurement one{};
    one.count = 1;
    one.samples[0] = s;
    uint8_t bytes[64];
    const size_t n = encodePayload(one, bytes, sizeof bytes);
    payload.insert(payload.end(), bytes + 2, bytes + n);  // the 19 v1 bytes of the sample
    append(payload, {0xDE, 0xAD, 0xBE, 0xEF});              // a v2 field per sample
  }
  append(payload, {0x01, 0x02, 0x03});  // a v2 field after the batch
  std::vector<uint8_t> stream = customFrame(2, static_cast<uint8_t>(MessageType::measurement), payload);
  append(stream, customFrame(7, static_cast<uint8_t>(MessageType::ping), {4, 3, 2, 1, 0xFF, 0xFF}));
  const Collected got = decodeAll(stream);
  ASSERT_EQ(got.frames.size(), 2u);
  EXPECT_EQ(got.frames[0].header.version, 2);
  EXPECT_TRUE(got.frames[0].message == rams::host::Message(expected));
  EXPECT_EQ(std::get<Ping>(got.frames[1].message).nonce, 0x01020304u);
}

TEST(Versioning, ElementSizeBelowTheKnownLayoutIsMalformed) {
  const Collected got = decodeAll(customFrame(1, static_cast<uint8_t>(MessageType::raw_imu),
                                              std::vector<uint8_t>(2 + 27, 0x00)));
  EXPECT_EQ(got.stats.malformed, 1u);  // count 0 anyway; now one with a short element size:
  std::vector<uint8_t> payload = {1, 27};
  payload.resize(2 + 27, 0);
  EXPECT_EQ(decodeAll(customFrame(1, static_cast<uint8_t>(MessageType::raw_imu), payload)).stats.malformed, 1u);
}

TEST(Versioning, NonFiniteFloatsFromTheWireAreMalformed) {
  std::vector<uint8_t> payload = {0x00, 0x00, 0xC0, 0x7F};  // quiet NaN as the first axis component
  payload.resize(24, 0);
  const Collected got = decodeAll(customFrame(1, static_cast<uint8_t>(MessageType::set_axis), payload));
  EXPECT_EQ(got.stats.malformed, 1u);
  EXPECT_EQ(got.frames.size(), 0u);
}

TEST(Versioning, UnknownEnumValuesPassThrough) {
  const Collected got = decodeAll(frameOf(Fault{static_cast<FaultCode>(200), 1, 0, 0}));
  ASSERT_EQ(got.frames.size(), 1u);
  EXPECT_EQ(static_cast<int>(std::get<Fault>(got.frames[0].message).code), 200);
  EXPECT_STREQ(describe(static_cast<FaultCode>(200)), "unknown fault code");
}
