// The CDC-ACM byte link over a fake endpoint layer: bulk IN packetisation and ZLPs, OUT flow control
// (the ring full -> OUT NAKed until the application reads), a host that closes the port, and the real
// application's COBS frames round-tripping through the link.
#include <gtest/gtest.h>

#include <optional>

#include "fake_flash.hpp"
#include "fake_usb_host.hpp"
#include "rams/app/application.hpp"
#include "rams/sim/ground_test.hpp"
#include "rams/sim/sensor_feed.hpp"
#include "rams/usb/cdc_acm.hpp"

namespace rams::test {
namespace {
constexpr uint8_t kClassInterface = 0x21;
constexpr uint8_t kBulkIn = 0x81, kBulkOut = 0x01;

struct OpenPort {
  OpenPort() {
    host.busReset();
    EXPECT_FALSE(host.control(setupPacket(0x00, usb::request::set_address, 3, 0, 0)).stalled);
    EXPECT_FALSE(host.control(setupPacket(0x00, usb::request::set_configuration, 1, 0, 0)).stalled);
    setDtr(true);
  }
  void setDtr(bool dtr) {
    EXPECT_FALSE(host.control(setupPacket(kClassInterface, 0x22, dtr ? 3 : 2, 0, 0)).stalled);
  }
  Bytes readAll(std::vector<size_t>* packets = nullptr) {
    return host.bulkIn(kBulkIn, [this] { cdc.poll(); }, packets);
  }
  size_t write(const Bytes& bytes) { return cdc.write(bytes.data(), bytes.size()); }
  usb::UsbIdentity identity{};
  FakeEndpoints endpoints;
  usb::CdcAcm cdc{endpoints, identity};
  UsbHost host{endpoints, cdc.device()};
};

Bytes pattern(size_t size, uint8_t seed = 0) {
  Bytes bytes(size);
  for (size_t i = 0; i < size; ++i) bytes[i] = static_cast<uint8_t>(seed + i * 7);
  return bytes;
}

TEST(UsbCdc, InStreamGoesOutInPacketsOfAtMost64Bytes) {
  OpenPort port;
  const Bytes bytes = pattern(200);
  EXPECT_EQ(port.write(bytes), 200u);
  std::vector<size_t> packets;
  EXPECT_EQ(port.readAll(&packets), bytes);
  EXPECT_EQ(packets, (std::vector<size_t>{64, 64, 64, 8}));
  EXPECT_EQ(port.cdc.droppedBytes(), 0u);
}

TEST(UsbCdc, ZeroLengthPacketAfterAFullPacketThatEndsATransfer) {
  OpenPort port;
  for (size_t size : {64u, 128u}) {
    port.write(pattern(size));
    std::vector<size_t> packets;
    EXPECT_EQ(port.readAll(&packets).size(), size);
    std::vector<size_t> expected(size / 64, 64);
    expected.push_back(0);
    EXPECT_EQ(packets, expected) << size;
  }
  // No ZLP after a short packet, and none when idle.
  port.write(pattern(65));
  std::vector<size_t> packets;
  port.readAll(&packets);
  EXPECT_EQ(packets, (std::vector<size_t>{64, 1}));
  port.cdc.poll();
  EXPECT_FALSE(port.endpoints.pending.count(kBulkIn));
}

TEST(UsbCdc, OnePacketInFlightUntilTheHostTakesIt) {
  OpenPort port;
  port.write(pattern(300));
  for (int i = 0; i < 5; ++i) port.cdc.poll();  // the fake fails on a second queued packet
  EXPECT_EQ(port.endpoints.pending.at(kBulkIn).size(), 64u);
  EXPECT_EQ(port.cdc.writeSpace(), usb::CdcAcm::kTransmitCapacity - 300 + 64);
  EXPECT_EQ(port.readAll().size(), 300u - 64u + 64u);
}

TEST(UsbCdc, TransmitRingFullRefusesTheRest) {
  OpenPort port;
  const Bytes big = pattern(usb::CdcAcm::kTransmitCapacity + 100);
  EXPECT_EQ(port.write(big), usb::CdcAcm::kTransmitCapacity);
  EXPECT_EQ(port.cdc.writeSpace(), 0u);
  const Bytes received = port.readAll();
  EXPECT_EQ(received, Bytes(big.begin(), big.begin() + usb::CdcAcm::kTransmitCapacity));
}

TEST(UsbCdc, OutFlowControlNaksUntilTheApplicationReads) {
  OpenPort port;
  Bytes sent;
  int accepted = 0;
  for (int i = 0; i < 20; ++i) {
    const Bytes packet = pattern(64, static_cast<uint8_t>(i));
    if (!port.host.bulkOut(kBulkOut, packet)) break;
    sent.insert(sent.end(), packet.begin(), packet.end());
    ++accepted;
    port.cdc.poll();
  }
  EXPECT_EQ(accepted, static_cast<int>(usb::CdcAcm::kReceiveCapacity / 64)) << "NAK once the ring is full";
  EXPECT_FALSE(port.endpoints.armed.count(kBulkOut));
  uint8_t buffer[600];
  EXPECT_EQ(port.cdc.read(buffer, 63), 63u);
  port.cdc.poll();
  EXPECT_FALSE(port.endpoints.armed.count(kBulkOut)) << "63 bytes free: still NAK";
  EXPECT_EQ(port.cdc.read(buffer + 63, 1), 1u);
  port.cdc.poll();
  EXPECT_TRUE(port.endpoints.armed.count(kBulkOut)) << "room for a packet: re-armed";
  ASSERT_TRUE(port.host.bulkOut(kBulkOut, Bytes{1, 2, 3}));  // a short packet
  sent.insert(sent.end(), {1, 2, 3});
  const size_t rest = port.cdc.read(buffer + 64, sizeof buffer - 64);
  EXPECT_EQ(Bytes(buffer, buffer + 64 + rest), sent);
  EXPECT_EQ(port.cdc.receiveOverruns(), 0u);
}

TEST(UsbCdc, ClosedPortDropsAndCountsWithoutBlocking) {
  OpenPort port;
  port.write(pattern(100));
  port.cdc.poll();  // 64 in flight, 36 queued
  port.setDtr(false);
  EXPECT_FALSE(port.cdc.hostOpen());
  port.cdc.poll();
  EXPECT_EQ(port.cdc.droppedBytes(), 36u) << "queued bytes discarded when the host closed";
  EXPECT_EQ(port.cdc.writeSpace(), usb::CdcAcm::kTransmitCapacity) << "the application never sees a full link";
  EXPECT_EQ(port.write(pattern(5000)), 5000u);
  EXPECT_EQ(port.cdc.droppedBytes(), 5036u);
  // The packet already in the controller's FIFO still goes when the host reads; nothing else does.
  port.endpoints.pending.erase(kBulkIn);
  port.cdc.device().onInComplete(1);
  for (int i = 0; i < 3; ++i) port.cdc.poll();
  EXPECT_FALSE(port.endpoints.pending.count(kBulkIn));
  // Reopened: new bytes flow again, and the open is reported once.
  EXPECT_TRUE(port.cdc.takeHostOpened());
  port.setDtr(true);
  EXPECT_TRUE(port.cdc.takeHostOpened());
  port.write(pattern(10));
  EXPECT_EQ(port.readAll(), pattern(10));
}

TEST(UsbCdc, CommandsAreReceivedWhileDtrIsLow) {
  OpenPort port;
  port.setDtr(false);
  ASSERT_TRUE(port.host.bulkOut(kBulkOut, Bytes{9, 8, 7}));  // a program that never raises DTR can still command
  uint8_t buffer[8];
  EXPECT_EQ(Bytes(buffer, buffer + port.cdc.read(buffer, sizeof buffer)), (Bytes{9, 8, 7}));
  port.cdc.poll();
  EXPECT_TRUE(port.endpoints.armed.count(kBulkOut));
}

TEST(UsbCdc, SerialStateNotifiedWhenTheHostOpensThePort) {
  OpenPort port;  // DTR raised
  port.cdc.poll();
  ASSERT_TRUE(port.endpoints.pending.count(0x82));
  EXPECT_EQ(port.endpoints.pending.at(0x82), (Bytes{0xA1, 0x20, 0, 0, 0, 0, 2, 0, 0x03, 0}));  // DCD | DSR
  port.endpoints.pending.erase(0x82);
  port.cdc.device().onInComplete(2);
  port.cdc.poll();
  EXPECT_FALSE(port.endpoints.pending.count(0x82)) << "once per open";
  port.setDtr(false);
  port.setDtr(true);
  port.cdc.poll();
  EXPECT_TRUE(port.endpoints.pending.count(0x82)) << "again at the next open";
}

TEST(UsbCdc, NotConfiguredDropsEverything) {
  usb::UsbIdentity identity{};
  FakeEndpoints endpoints;
  usb::CdcAcm cdc{endpoints, identity};
  const Bytes bytes = pattern(40);
  EXPECT_EQ(cdc.write(bytes.data(), bytes.size()), 40u);
  cdc.poll();
  EXPECT_TRUE(endpoints.pending.empty());
  EXPECT_EQ(cdc.droppedBytes(), 40u);
}

TEST(UsbCdc, HaltedBulkInResumesAfterClearFeature) {
  OpenPort port;
  ASSERT_FALSE(port.host.control(setupPacket(0x02, usb::request::set_feature, 0, kBulkIn, 0)).stalled);
  port.write(pattern(10));
  port.cdc.poll();
  EXPECT_FALSE(port.endpoints.pending.count(kBulkIn)) << "nothing sent on a halted endpoint";
  ASSERT_FALSE(port.host.control(setupPacket(0x02, usb::request::clear_feature, 0, kBulkIn, 0)).stalled);
  EXPECT_EQ(port.readAll(), pattern(10));
}

TEST(UsbCdc, BusResetWhileStreamingStartsClean) {
  OpenPort port;
  port.write(pattern(100));
  port.cdc.poll();
  port.host.busReset();
  EXPECT_FALSE(port.cdc.hostOpen());
  port.cdc.poll();
  EXPECT_TRUE(port.endpoints.pending.empty());
  OpenPort* again = &port;
  again->host.control(setupPacket(0x00, usb::request::set_address, 4, 0, 0));
  again->host.control(setupPacket(0x00, usb::request::set_configuration, 1, 0, 0));
  again->setDtr(true);
  again->write(pattern(70));
  EXPECT_EQ(again->readAll(), pattern(70));
}

class ManualPlatform final : public app::Platform {
 public:
  uint64_t now = 0;
  uint64_t nowMicroseconds() override { return now; }
  void kickWatchdog() override {}
  void reboot() override {}
  app::ResetCause resetCause() const override { return app::ResetCause::power_on; }
};

// The real application with the CDC link: commands in as bulk OUT packets, frames out as bulk IN.
TEST(UsbCdc, ApplicationFramesRoundTripThroughTheLink) {
  OpenPort port;
  ManualPlatform platform;
  drivers::models::SimulatedSpiBus bus;
  FakeFlash flash;
  sim::SensorFeed feed{bus, sim::groundTestProfile()};
  app::Application application(platform, port.cdc, bus, flash, app::DeviceIdentity{"RAMS-USB-TEST", "0.1.0"});
  application.boot();

  // A ping split across OUT packets the way a host write might be.
  uint8_t frame[proto::kMaxFrameSize];
  proto::FrameHeader header;
  header.sequence = 77;
  const size_t size = proto::encodeFrame(header, proto::Ping{0xC0FFEE}, frame, sizeof frame);
  ASSERT_GT(size, 0u);
  Bytes command(frame, frame + size);
  for (size_t offset = 0; offset < command.size(); offset += 5) {
    const Bytes piece(command.begin() + static_cast<long>(offset),
                      command.begin() + static_cast<long>(std::min(command.size(), offset + 5)));
    ASSERT_TRUE(port.host.bulkOut(kBulkOut, piece));
    port.cdc.poll();
  }

  proto::FrameDecoder decoder;
  int pongs = 0, measurements = 0, hellos = 0;
  auto collect = [&](const Bytes& bytes) {
    decoder.feed(bytes.data(), bytes.size(), [&](const proto::DecodedFrame& decoded) {
      proto::Pong pong;
      if (proto::decodePayload(decoded, pong) && pong.nonce == 0xC0FFEE) ++pongs;
      if (decoded.header.type == proto::MessageType::measurement) ++measurements;
      if (decoded.header.type == proto::MessageType::hello) ++hellos;
    });
  };
  for (int i = 0; i < 2000; ++i) {
    platform.now += 1000;
    feed.step(platform.now);
    application.sample(platform.now);
    application.poll();
    collect(port.readAll());
  }
  EXPECT_EQ(hellos, 1);
  EXPECT_EQ(pongs, 1);
  EXPECT_GT(measurements, 10);
  EXPECT_EQ(decoder.stats().crc_errors + decoder.stats().cobs_errors + decoder.stats().malformed, 0u);
  EXPECT_EQ(application.droppedFrames(), 0u);
  EXPECT_EQ(port.cdc.droppedBytes(), 0u);
}

}  // namespace
}  // namespace rams::test
