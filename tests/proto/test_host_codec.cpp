#include <gtest/gtest.h>

#include <limits>

#include "rams/proto/host_codec.hpp"

using namespace rams::proto;

TEST(HostCodec, LongBatchesAreSplitWithConsecutiveSequencesAndRebasedTimes) {
  host::Measurement batch;
  for (uint32_t i = 0; i < 20; ++i) batch.samples.push_back({i * 1000, 0.001f * i, 1e-4f, 0, 0, 0});
  FrameHeader first;
  first.sequence = 65534;  // wraps inside the batch
  first.device_time_us = 5'000'000;
  std::vector<uint8_t> wire;
  EXPECT_EQ(host::encodeFrames(first, batch, wire), 1);  // 3 frames: 65534, 65535, 0
  const auto frames = host::StreamDecoder().feed(wire);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].header.sequence, 65534);
  EXPECT_EQ(frames[1].header.sequence, 65535);
  EXPECT_EQ(frames[2].header.sequence, 0);
  size_t index = 0;
  for (const host::Frame& frame : frames) {
    for (const MeasurementSample& sample : std::get<host::Measurement>(frame.message).samples) {
      EXPECT_EQ(frame.header.device_time_us + sample.time_offset_us, first.device_time_us + index * 1000);
      EXPECT_EQ(sample.angle_rad, batch.samples[index].angle_rad);
      ++index;
    }
  }
  EXPECT_EQ(index, 20u);
  EXPECT_EQ(std::get<host::Measurement>(frames[2].message).samples.size(), 4u);
}

TEST(HostCodec, EncodeFrameRejectsWhatOneFrameCannotCarry) {
  host::RawImu raw;
  raw.samples.resize(kMaxRawImuSamples + 1);
  EXPECT_THROW(host::encodeFrame(FrameHeader{}, raw), std::invalid_argument);
  EXPECT_THROW(host::encodeFrame(FrameHeader{}, host::Measurement{}), std::invalid_argument);
  std::vector<uint8_t> out;
  EXPECT_THROW(host::encodeFrames(FrameHeader{}, host::Measurement{}, out), std::invalid_argument);
  SetAxis nan_axis;
  nan_axis.axis[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(host::encodeFrame(FrameHeader{}, nan_axis), std::invalid_argument);
}

TEST(HostCodec, NonBatchMessagesTakeOneSequenceNumber) {
  std::vector<uint8_t> out;
  FrameHeader header;
  header.sequence = 10;
  EXPECT_EQ(host::encodeFrames(header, Ping{1}, out), 11);
  EXPECT_EQ(out, host::encodeFrame(header, Ping{1}));
}

TEST(HostCodec, TextFields) {
  EXPECT_EQ(host::toString(host::toTextField("RAMS-1")), "RAMS-1");
  EXPECT_EQ(host::toString(host::toTextField("0123456789abcdef")), "0123456789abcdef");
  EXPECT_THROW(host::toTextField("0123456789abcdefg"), std::invalid_argument);
  EXPECT_THROW(host::toTextField("tab\there"), std::invalid_argument);
}

TEST(HostCodec, DescribeIsOneReadableLine) {
  Hello hello;
  hello.serial_number = host::toTextField("RAMS-7");
  const std::string line = host::describe(host::Frame{FrameHeader{1, MessageType::hello, 3, 42}, hello});
  EXPECT_NE(line.find("hello"), std::string::npos);
  EXPECT_NE(line.find("RAMS-7"), std::string::npos);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  const std::string nack = host::describe(
      host::Frame{FrameHeader{}, Nack{9, MessageType::set_axis, ResultCode::invalid_argument}});
  EXPECT_NE(nack.find("set_axis"), std::string::npos);
  EXPECT_NE(nack.find("invalid argument"), std::string::npos);
}

TEST(HostCodec, TypeOfMatchesEveryAlternative) {
  EXPECT_EQ(host::typeOf(host::Measurement{}), MessageType::measurement);
  EXPECT_EQ(host::typeOf(host::RawImu{}), MessageType::raw_imu);
  EXPECT_EQ(host::typeOf(Reboot{}), MessageType::reboot);
  EXPECT_EQ(std::variant_size_v<host::Message>, 19u);
}
