// A simulated device for the application tests: the application on the chip models (moved by a motion
// profile through the sensor simulator), a fake link that records every frame, a fake flash.
#pragma once
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "fake_flash.hpp"
#include "rams/app/application.hpp"
#include "rams/sim/ground_test.hpp"
#include "rams/sim/sensor_feed.hpp"

namespace rams::test {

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
  std::pair<proto::MessageType, proto::ResultCode> answer(uint16_t command_sequence) const {
    for (const auto& ack : all<proto::Ack>())
      if (ack.command_sequence == command_sequence) return {proto::MessageType::ack, ack.result};
    for (const auto& nack : all<proto::Nack>())
      if (nack.command_sequence == command_sequence) return {proto::MessageType::nack, nack.result};
    return {proto::MessageType::ping, proto::ResultCode::ok};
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

// One simulated device: the application on the chip models, a recording link and a fake flash.
struct DeviceRig {
  DeviceRig() = default;
  explicit DeviceRig(const sim::MotionProfile& profile) : feed{bus, profile} {}
  DeviceRig(const sim::MotionProfile& profile, const sim::Mounting& mounting, uint64_t seed)
      : feed{bus, profile, mounting, seed} {}
  void boot() {
    application.emplace(platform, link, bus, flash, app::DeviceIdentity{"RAMS-UNIT", "0.1.0"});
    application->boot();
    ++boots;
  }
  // Runs `seconds` of 1 kHz samples, serving commands as it goes; `each` sees every output.
  template <class Each>
  void run(double seconds, Each&& each) {
    const int samples = static_cast<int>(seconds * 1000);
    for (int i = 0; i < samples; ++i) {
      platform.now += 1000;
      feed.step(platform.now);
      application->sample(platform.now);
      application->poll();
      each(application->lastOutput());
    }
  }
  void run(double seconds) {
    run(seconds, [](const core::AngleOutput<float>&) {});
  }
  // Like run(), but sampled the way the board samples: the chip models' data-ready edges through a
  // SampleScheduler (a fresh one per boot, as the clock restarts), polled once per 1 ms tick.
  void runDataReady(double seconds) {
    if (!scheduler || scheduler_boot != boots) scheduler.emplace();
    scheduler_boot = boots;
    const int ticks = static_cast<int>(seconds * 1000);
    for (int i = 0; i < ticks; ++i) {
      platform.now += 1000;
      feed.step(platform.now);
      data_ready.poll(*scheduler, bus.accelDataReadyEdges(), bus.gyroDataReadyEdges(), platform.now);
      app::SampleTiming timing;
      if (scheduler->due(platform.now, timing)) {
        application->sample(timing);
        ++samples_taken;
      }
      application->poll();
    }
  }
  // Calibrates on the looped ground test and accepts the proposed axis, as an operator would.
  bool calibrate(uint8_t accept_flags = 0) {
    link.command(proto::StartCalibration{});
    for (int i = 0; i < 400 && !(application->lastOutput().status & core::proposal_pending); ++i) run(0.1);
    if (!(application->lastOutput().status & core::proposal_pending)) return false;
    return accept(accept_flags);
  }
  bool accept(uint8_t accept_flags = 0) {
    const uint16_t sequence = link.command(proto::AcceptCalibration{accept_flags, proto::ZeroSource::remote});
    run(0.01);
    const auto results = link.all<proto::CalibrationResult>();
    return link.answer(sequence).first == proto::MessageType::ack && !results.empty() &&
           results.back().state == proto::CalibrationState::applied;
  }
  ManualPlatform platform;
  RecordingLink link;
  drivers::models::SimulatedSpiBus bus;
  FakeFlash flash;
  sim::SensorFeed feed{bus, sim::groundTestProfile()};
  std::optional<app::Application> application;
  std::optional<app::SampleScheduler> scheduler;
  app::DataReadyPoller data_ready;
  int boots = 0, scheduler_boot = -1;
  uint64_t samples_taken = 0;
};

}  // namespace rams::test
