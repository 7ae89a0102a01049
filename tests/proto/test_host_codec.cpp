#include <gtest/gtest.h>

#include <limits>

#include "rams/host/codec.hpp"

using namespace rams::proto;

TEST(HostCodec, LongBatchesAreSplitWithConsecutiveSequencesAndRebasedTimes) {
  rams::host::Measurement batch;
  for (uint32_t i = 0; i < 20; ++i) batch.samples.push_back({i * 1000, 0.001f * i, 1e-4f, 0, 0, 0});
  FrameHeader first;
  first.sequence = 65534;  // wraps inside the batch
  first.device_time_us = 5'000'000;
  std::vector<uint8_t> wire;
  EXPECT_EQ(rams::host::encodeFrames(first, batch, wire), 1);  // 3 frames: 65534, 65535, 0
  const auto frames = rams::host::StreamDecoder().feed(wire);
  ASSERT_EQ(frames.size(), 3u);
  EXPECT_EQ(frames[0].header.sequence, 65534);
  EXPECT_EQ(frames[1].header.sequence, 65535);
  EXPECT_EQ(frames[2].header.sequence, 0);
  size_t index = 0;
  for (const rams::host::Frame& frame : frames) {
    for (const MeasurementSample& sample : std::get<rams::host::Measurement>(frame.message).samples) {
      EXPECT_EQ(frame.header.device_time_us + sample.time_offset_us, first.device_time_us + index * 1000);
      EXPECT_EQ(sample.angle_rad, batch.samples[index].angle_rad);
      ++index;
    }
  }
  EXPECT_EQ(index, 20u);
  EXPECT_EQ(std::get<rams::host::Measurement>(frames[2].message).samples.size(), 4u);
}

TEST(HostCodec, EncodeFrameRejectsWhatOneFrameCannotCarry) {
  rams::host::RawImu raw;
  raw.samples.resize(kMaxRawImuSamples + 1);
  EXPECT_THROW(rams::host::encodeFrame(FrameHeader{}, raw), std::invalid_argument);
  EXPECT_THROW(rams::host::encodeFrame(FrameHeader{}, rams::host::Measurement{}), std::invalid_argument);
  std::vector<uint8_t> out;
  EXPECT_THROW(rams::host::encodeFrames(FrameHeader{}, rams::host::Measurement{}, out), std::invalid_argument);
  SetAxis nan_axis;
  nan_axis.axis[0] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(rams::host::encodeFrame(FrameHeader{}, nan_axis), std::invalid_argument);
}

TEST(HostCodec, NonBatchMessagesTakeOneSequenceNumber) {
  std::vector<uint8_t> out;
  FrameHeader header;
  header.sequence = 10;
  EXPECT_EQ(rams::host::encodeFrames(header, Ping{1}, out), 11);
  EXPECT_EQ(out, rams::host::encodeFrame(header, Ping{1}));
}

TEST(HostCodec, TextFields) {
  EXPECT_EQ(rams::host::toString(rams::host::toTextField("RAMS-1")), "RAMS-1");
  EXPECT_EQ(rams::host::toString(rams::host::toTextField("0123456789abcdef")), "0123456789abcdef");
  EXPECT_THROW(rams::host::toTextField("0123456789abcdefg"), std::invalid_argument);
  EXPECT_THROW(rams::host::toTextField("tab\there"), std::invalid_argument);
}

TEST(HostCodec, DescribeIsOneReadableLine) {
  Hello hello;
  hello.serial_number = rams::host::toTextField("RAMS-7");
  const std::string line = rams::host::describe(rams::host::Frame{FrameHeader{1, MessageType::hello, 3, 42}, hello});
  EXPECT_NE(line.find("hello"), std::string::npos);
  EXPECT_NE(line.find("RAMS-7"), std::string::npos);
  EXPECT_EQ(line.find('\n'), std::string::npos);
  const std::string nack = rams::host::describe(
      rams::host::Frame{FrameHeader{}, Nack{9, MessageType::set_axis, ResultCode::invalid_argument}});
  EXPECT_NE(nack.find("set_axis"), std::string::npos);
  EXPECT_NE(nack.find("invalid argument"), std::string::npos);
}

TEST(HostCodec, TypeOfMatchesEveryAlternative) {
  EXPECT_EQ(rams::host::typeOf(rams::host::Measurement{}), MessageType::measurement);
  EXPECT_EQ(rams::host::typeOf(rams::host::RawImu{}), MessageType::raw_imu);
  EXPECT_EQ(rams::host::typeOf(Reboot{}), MessageType::reboot);
  EXPECT_EQ(std::variant_size_v<rams::host::Message>, 19u);
}
