// The application's command handling and fault reporting, on the host, with the real drivers reading
// the chip models and a fake link that records every frame.
#include "rams/app/application.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <vector>

#include "fake_flash.hpp"
#include "rams/board/ground_test.hpp"
#include "rams/board/sensor_feed.hpp"

namespace rams::test {
namespace {
using proto::MessageType;
using proto::ResultCode;

class RecordingLink final : public app::ByteLink {
 public:
  size_t write(const uint8_t* data, size_t size) override {
    const size_t taken = std::min(size, writeSpace());
    decoder.feed(data, taken, [this](const proto::DecodedFrame& frame) {
      frames.push_back({frame.header, std::vector<uint8_t>(frame.payload, frame.payload + frame.payload_size)});
    });
    return taken;
  }
  size_t writeSpace() const override { return space; }
  size_t read(uint8_t* data, size_t capacity) override {
    size_t count = 0;
    while (count < capacity && position < incoming.size()) data[count++] = incoming[position++];
    return count;
  }
  template <class Message>
  uint16_t command(const Message& message) {
    uint8_t frame[proto::kMaxFrameSize];
    proto::FrameHeader header;
    header.sequence = ++sequence;
    const size_t size = proto::encodeFrame(header, message, frame, sizeof frame);
    incoming.insert(incoming.end(), frame, frame + size);
    return sequence;
  }
  struct Frame {
    proto::FrameHeader header;
    std::vector<uint8_t> payload;
  };
  template <class Message>
  std::vector<Message> all() const {
    std::vector<Message> result;
    for (const Frame& frame : frames) {
      Message message;
      if (frame.header.type == Message::kType && proto::decodePayload(frame.payload.data(), frame.payload.size(), message))
        result.push_back(message);
    }
    return result;
  }
  // The ack or nack of command `sequence`: its type, or ping when there is none.
  std::pair<MessageType, ResultCode> answer(uint16_t command_sequence) const {
    for (const auto& ack : all<proto::Ack>())
      if (ack.command_sequence == command_sequence) return {MessageType::ack, ack.result};
    for (const auto& nack : all<proto::Nack>())
      if (nack.command_sequence == command_sequence) return {MessageType::nack, nack.result};
    return {MessageType::ping, ResultCode::ok};
  }
  proto::FrameDecoder decoder;
  std::vector<Frame> frames;
  std::vector<uint8_t> incoming;
  size_t position = 0;
  size_t space = 1 << 20;
  uint16_t sequence = 0;
};

class ManualPlatform final : public app::Platform {
 public:
  uint64_t now = 0;
  int reboots = 0;
  uint64_t nowMicroseconds() override { return now; }
  void kickWatchdog() override {}
  void reboot() override { ++reboots; }
  app::ResetCause resetCause() const override { return app::ResetCause::power_on; }
};

class ApplicationTest : public ::testing::Test {
 protected:
  void boot() {
    application.emplace(platform, link, bus, flash, app::DeviceIdentity{"RAMS-UNIT", "0.1.0"});
    application->boot();
  }
  // Runs `seconds` of 1 kHz samples, serving commands as it goes.
  void run(double seconds) {
    const int samples = static_cast<int>(seconds * 1000);
    for (int i = 0; i < samples; ++i) {
      platform.now += 1000;
      feed.step(platform.now);
      application->sample(platform.now);
      application->poll();
    }
  }
  ManualPlatform platform;
  RecordingLink link;
  drivers::models::SimulatedSpiBus bus;
  FakeFlash flash;
  board::SensorFeed feed{bus, board::groundTestProfile()};
  std::optional<app::Application> application;
};

TEST_F(ApplicationTest, BootSaysHelloWithChipIdsAndMeasuresAtTheOutputRate) {
  boot();
  run(1.0);
  const auto hellos = link.all<proto::Hello>();
  ASSERT_EQ(hellos.size(), 1u);
  EXPECT_EQ(hellos[0].accel_chip_id, 0xED);
  EXPECT_EQ(hellos[0].gyro_chip_id, 0x0F);
  EXPECT_EQ(hellos[0].output_rate_hz, 100.0f);
  size_t samples = 0;
  for (const auto& measurement : link.all<proto::Measurement>()) samples += measurement.count;
  EXPECT_NEAR(static_cast<double>(samples), 100.0, 2.0);
  EXPECT_TRUE(link.all<proto::Fault>().empty());
}

TEST_F(ApplicationTest, WrongChipAtBootIsAFaultAndNoAngleIsSent) {
  bus.adxl355.setIdentity(0xAD, 0x1D, 0x00);
  boot();
  run(0.5);
  const auto faults = link.all<proto::Fault>();
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0].code, proto::FaultCode::accel_lost);
  EXPECT_EQ(faults[0].active, 1);
  EXPECT_EQ(link.all<proto::Hello>().at(0).accel_chip_id, 0);
  EXPECT_TRUE(link.all<proto::Measurement>().empty());
  const uint16_t calibrate = link.command(proto::StartCalibration{});
  run(0.01);
  EXPECT_EQ(link.answer(calibrate), std::make_pair(MessageType::nack, ResultCode::busy));
}

TEST_F(ApplicationTest, FrozenGyroIsDetectedAndRecoveryIsReported) {
  boot();
  run(0.5);
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::frozen);
  run(0.5);
  auto faults = link.all<proto::Fault>();
  ASSERT_GE(faults.size(), 1u);
  EXPECT_EQ(faults[0].code, proto::FaultCode::gyro_lost);
  EXPECT_EQ(faults[0].active, 1);
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::none);
  run(1.5);  // re-initialised within a second
  faults = link.all<proto::Fault>();
  EXPECT_EQ(faults.back().code, proto::FaultCode::gyro_lost);
  EXPECT_EQ(faults.back().active, 0);
  EXPECT_FALSE(link.all<proto::Measurement>().empty());
}

TEST_F(ApplicationTest, CommandsAreAnsweredWithAckOrTheRightNack) {
  boot();
  run(0.1);
  proto::SetConfig too_fast;
  too_fast.fields = proto::config_fields::output_rate;
  too_fast.output_rate_hz = 5000;
  const uint16_t bad_rate = link.command(too_fast);
  proto::SetAxis not_unit;
  not_unit.axis = {1, 1, 0};
  const uint16_t bad_axis = link.command(not_unit);
  const uint16_t zero = link.command(proto::SetZero{});
  const uint16_t cancel = link.command(proto::CancelCalibration{});
  proto::StartCalibration two;
  two.positions_needed = 2;
  const uint16_t too_few = link.command(two);
  const uint16_t calibrate = link.command(proto::StartCalibration{});
  const uint16_t again = link.command(proto::StartCalibration{});
  const uint16_t hello_to_device = link.command(proto::Hello{});
  proto::Ping ping;
  ping.nonce = 77;
  const uint16_t pinged = link.command(ping);
  run(0.01);
  EXPECT_EQ(link.answer(bad_rate), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(bad_axis), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(zero), std::make_pair(MessageType::nack, ResultCode::not_calibrated));
  EXPECT_EQ(link.answer(cancel), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(too_few), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(calibrate), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_EQ(link.answer(again), std::make_pair(MessageType::nack, ResultCode::busy));
  EXPECT_EQ(link.answer(hello_to_device), std::make_pair(MessageType::nack, ResultCode::unknown_command));
  EXPECT_EQ(link.answer(pinged), std::make_pair(MessageType::ack, ResultCode::ok));
  ASSERT_EQ(link.all<proto::Pong>().size(), 1u);
  EXPECT_EQ(link.all<proto::Pong>()[0].nonce, 77u);
}

TEST_F(ApplicationTest, CalibrationIsStoredAndSurvivesAReboot) {
  boot();
  link.command(proto::StartCalibration{});
  run(25);
  const auto results = link.all<proto::CalibrationResult>();
  ASSERT_EQ(results.size(), 1u);
  ASSERT_EQ(results[0].accepted, 1);
  EXPECT_FALSE(link.all<proto::CalibrationProgress>().empty());
  proto::Reboot reboot;
  const uint16_t rebooted = link.command(reboot);
  run(0.3);
  EXPECT_EQ(link.answer(rebooted), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_TRUE(application->rebootRequested());
  EXPECT_EQ(platform.reboots, 1);
  boot();
  const proto::Hello hello = link.all<proto::Hello>().back();
  EXPECT_TRUE(hello.flags & proto::hello_flags::axis_valid);
  for (int i = 0; i < 3; ++i) EXPECT_FLOAT_EQ(hello.axis[i], results[0].axis[i]);
}

TEST_F(ApplicationTest, StorageFailureIsANackAndTheOldSettingsStay) {
  boot();
  run(0.1);
  flash.cutPowerAfter(10);
  proto::SetConfig rate;
  rate.fields = proto::config_fields::output_rate;
  rate.output_rate_hz = 10;
  const uint16_t sequence = link.command(rate);
  run(0.01);
  EXPECT_EQ(link.answer(sequence), std::make_pair(MessageType::nack, ResultCode::storage_error));
  EXPECT_EQ(application->settings().output_rate_hz, 100.0f);
}

TEST_F(ApplicationTest, FullLinkDropsMeasurementsButCountsAndReportsThem) {
  boot();
  run(0.1);
  link.space = 300;  // room for a control frame, not for measurements plus the reserve
  run(1.5);
  EXPECT_GT(application->droppedFrames(), 0u);
  link.space = 1 << 20;
  run(1.1);
  bool reported = false;
  for (const auto& fault : link.all<proto::Fault>()) reported |= fault.code == proto::FaultCode::output_overrun;
  EXPECT_TRUE(reported);
}

TEST_F(ApplicationTest, RawStreamingSendsEverySample) {
  boot();
  proto::SetConfig raw;
  raw.fields = proto::config_fields::raw_streaming;
  raw.raw_streaming = 1;
  link.command(raw);
  run(1.0);
  size_t samples = 0;
  for (const auto& frame : link.all<proto::RawImu>()) samples += frame.count;
  EXPECT_NEAR(static_cast<double>(samples), 1000.0, 10.0);
}

}  // namespace
}  // namespace rams::test
