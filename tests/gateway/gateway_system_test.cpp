// The real rams-gateway process between a fake device on a pseudo-terminal and a scripted WebSocket server.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <cstring>
#include <fstream>
#include <numeric>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "gateway_system.hpp"
#include "rams/proto/frame_codec.hpp"

namespace rams::host::test {
namespace {

using namespace std::chrono_literals;
namespace json = proto::json;

TEST_F(GatewaySystem, ExactCountsThroughServerOutage) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s)) << "no device_hello reached the server";
  device.sendMeasurements(500);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 500; }, 10s));
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 0; }, 5s)) << status().dump();
  server.stop();
  for (int i = 0; i < 10; ++i) {
    device.sendMeasurements(100);
    std::this_thread::sleep_for(50ms);
  }
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 1000; }, 5s))
      << status().dump();
  server.start();
  device.sendMeasurements(500);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 2000; }, 15s)) << server.uniqueSamples(kSerial);
  expectExactly(server, 2000);
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 0; }, 5s)) << "acked rows stay";
  EXPECT_GE(server.helloCount(), 2u);
  EXPECT_EQ(gateway_->terminate(), 0);
}

TEST_F(GatewaySystem, ServerUnreachableAtStart) {
  FakeDevice device(devicePath(), kSerial);
  ScriptedServer server;
  server.stop();  // the port is known but nobody listens: connection refused
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return deviceLink("up"); }, 10s));
  std::this_thread::sleep_for(300ms);
  device.sendMeasurements(400);
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 400; }, 5s)) << status().dump();
  EXPECT_NE(uplinkState(), "connected");
  server.start();
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 400; }, 10s)) << server.uniqueSamples(kSerial);
  expectExactly(server, 400);
}

TEST_F(GatewaySystem, GarbageAndBitErrorsAreCountedAndSkipped) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s));
  for (int round = 0; round < 20; ++round) {
    device.sendMeasurements(40);
    device.sendGarbage(97 + static_cast<std::size_t>(round));
    device.sendCorruptedFrame();
  }
  device.sendMeasurements(40);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 840; }, 10s)) << server.uniqueSamples(kSerial);
  expectExactly(server, 840);
  EXPECT_GE(deviceValue("crc_errors"), 20) << status().dump();
  const std::string metrics = httpGet(status_port_, "/metrics");
  EXPECT_NE(metrics.find("rams_gateway_device_crc_errors_total"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("rams_gateway_uplink_connected 1"), std::string::npos) << metrics;
  EXPECT_GT(deviceValue("dropped_bytes"), 20 * 97) << status().dump();
  EXPECT_TRUE(gateway_->running());
}

TEST_F(GatewaySystem, DeviceUnplugAndReplug) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s));
  device.sendMeasurements(300);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 300; }, 10s));
  device.unplug();
  ASSERT_TRUE(waitUntil([&] { return deviceLink("down"); }, 5s)) << status().dump();
  std::this_thread::sleep_for(300ms);  // retries against a missing path
  device.plug();
  ASSERT_TRUE(waitUntil([&] { return deviceLink("up"); }, 5s)) << status().dump();
  std::this_thread::sleep_for(200ms);
  device.sendMeasurements(300);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 600; }, 10s)) << server.uniqueSamples(kSerial);
  expectExactly(server, 600);
  EXPECT_GE(deviceValue("opens"), 2);
}

TEST_F(GatewaySystem, KillNineWithBacklogLosesNothing) {
  ScriptedServer server;
  server.stop();
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return deviceLink("up"); }, 10s));
  std::this_thread::sleep_for(300ms);
  device.sendMeasurements(1000);
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 1000; }, 5s)) << status().dump();
  gateway_->kill9();
  device.releaseExclusive();
  server.start();
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 1000; }, 10s)) << server.uniqueSamples(kSerial);
  device.sendMeasurements(200);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 1200; }, 10s)) << server.uniqueSamples(kSerial);
  expectExactly(server, 1200);
}

TEST_F(GatewaySystem, KillNineMidStreamNeverDuplicatesOrReusesSeq) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s));
  std::atomic<bool> streaming{true};
  std::thread stream([&] {
    while (streaming) {
      device.sendMeasurements(16);
      std::this_thread::sleep_for(5ms);
    }
  });
  std::this_thread::sleep_for(700ms);
  gateway_->kill9();
  device.releaseExclusive();
  std::this_thread::sleep_for(200ms);
  startGateway(server.url());
  std::this_thread::sleep_for(800ms);
  streaming = false;
  stream.join();
  const std::uint64_t sent = device.nextSample();
  // Whatever the gateway read after its last commit is gone with the process, but every stored sample arrives
  // exactly once, in order, and everything sent after the restart arrives.
  ASSERT_TRUE(waitUntil([&] {
    const auto indices = server.sampleIndices(kSerial);
    return !indices.empty() && indices.back() == sent - 1;
  }, 10s));
  const auto indices = server.sampleIndices(kSerial);
  for (std::size_t i = 1; i < indices.size(); ++i) ASSERT_LT(indices[i - 1], indices[i]) << "duplicate or reorder at " << i;
  const auto seqs = server.seqsInFirstArrivalOrder(kSerial);
  for (std::size_t i = 0; i < seqs.size(); ++i) ASSERT_EQ(seqs[i], i + 1);
  EXPECT_GT(indices.size(), sent * 8 / 10) << "lost more than the in-memory tail of one process";
}

TEST_F(GatewaySystem, OutboxFullDropsOldestWithExactCount) {
  ScriptedServer server;
  server.stop();
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url(), {"--outbox_max_bytes", "40000", "--max_batch_measurements", "50"});
  ASSERT_TRUE(waitUntil([&] { return deviceLink("up"); }, 10s));
  std::this_thread::sleep_for(300ms);
  for (int i = 0; i < 60; ++i) {
    device.sendMeasurements(50);
    std::this_thread::sleep_for(10ms);
  }
  ASSERT_TRUE(waitUntil([&] {
    return outboxValue("measurements") + outboxValue("dropped_measurements") == 3000;
  }, 5s)) << status().dump();
  const auto dropped = static_cast<std::uint64_t>(outboxValue("dropped_measurements"));
  ASSERT_GT(dropped, 0u);
  server.start();
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) + server.droppedReported(kSerial) == 3000; }, 10s))
      << server.uniqueSamples(kSerial) << " + " << server.droppedReported(kSerial);
  EXPECT_EQ(server.droppedReported(kSerial), dropped);
  // The newest survive, contiguous up to the last sample sent.
  const auto indices = server.sampleIndices(kSerial);
  ASSERT_FALSE(indices.empty());
  for (std::size_t i = 0; i < indices.size(); ++i) ASSERT_EQ(indices[i], dropped + i);
  const auto seqs = server.seqsInFirstArrivalOrder(kSerial);
  for (std::size_t i = 0; i < seqs.size(); ++i) ASSERT_EQ(seqs[i], i + 1) << "a dropped seq left a gap";
}

// Events have no ack of their own: one lost on the way, then a kill -9, still arrives, exactly once after
// de-duplication, and leaves the outbox only when the batch fencing it is acknowledged.
TEST_F(GatewaySystem, EventsAreResentUntilTheirFenceIsAcknowledged) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s));
  device.sendMeasurements(200);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 200; }, 10s));
  auto resets = [&] {
    std::size_t count = 0;
    for (const auto& event : server.events()) count += event.kind == json::EventKind::device_reset;
    return count;
  };
  server.setDiscarding(true);
  device.restart();
  device.sendMeasurements(100);
  ASSERT_TRUE(waitUntil([&] { return outboxValue("events") == 1 && outboxValue("measurements") == 100; }, 5s))
      << status().dump();
  std::this_thread::sleep_for(300ms);  // written to the connection, and lost there
  EXPECT_EQ(resets(), 0u);
  EXPECT_EQ(server.uniqueSamples(kSerial), 200u);
  gateway_->kill9();
  device.releaseExclusive();
  server.setDiscarding(false);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return resets() == 1; }, 10s)) << "the stored device_reset never arrived";
  ASSERT_TRUE(waitUntil([&] { return outboxValue("events") == 0 && outboxValue("measurements") == 0; }, 10s))
      << status().dump();
  // Once acknowledged it is gone for good: another reconnect does not bring it back.
  server.stop();
  server.start();
  device.sendMeasurements(50);
  ASSERT_TRUE(waitUntil([&] { return server.uniqueSamples(kSerial) == 350; }, 10s)) << server.uniqueSamples(kSerial);
  EXPECT_EQ(resets(), 1u);
  EXPECT_EQ(server.repeatedEvents(), 0u);
  expectExactly(server, 350);
}

TEST_F(GatewaySystem, CommandsAreAnsweredOrTimedOut) {
  ScriptedServer server;
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.deviceHellos() > 0; }, 10s));
  auto resultOf = [&](const std::string& id) -> std::optional<ReceivedCommandResult> {
    std::optional<ReceivedCommandResult> last;
    for (const auto& result : server.commandResults())
      if (result.id == id) last = result;
    return last;
  };
  auto command = [&](const std::string& id, json::CommandKind kind, std::uint32_t timeout_ms) {
    json::Command c;
    c.id = id;
    c.device = kSerial;
    c.kind = kind;
    c.timeout_ms = timeout_ms;
    server.sendCommand(c);
  };
  command("zero-1", json::CommandKind::zero, 2000);
  ASSERT_TRUE(waitUntil([&] { return resultOf("zero-1").has_value(); }, 5s));
  EXPECT_EQ(resultOf("zero-1")->state, json::CommandState::done);

  device.setAnswer(CommandAnswer::nack_busy);
  command("zero-2", json::CommandKind::zero, 2000);
  ASSERT_TRUE(waitUntil([&] { return resultOf("zero-2").has_value(); }, 5s));
  EXPECT_EQ(resultOf("zero-2")->state, json::CommandState::failed);
  EXPECT_EQ(resultOf("zero-2")->code, "busy");

  device.setAnswer(CommandAnswer::silent);
  const auto sent_at = std::chrono::steady_clock::now();
  command("zero-3", json::CommandKind::zero, 300);
  ASSERT_TRUE(waitUntil([&] { return resultOf("zero-3").has_value(); }, 5s));
  EXPECT_EQ(resultOf("zero-3")->state, json::CommandState::timed_out);
  EXPECT_GE(std::chrono::steady_clock::now() - sent_at, 300ms);

  device.setAnswer(CommandAnswer::ack);
  command("cal-1", json::CommandKind::calibrate, 2000);
  ASSERT_TRUE(waitUntil([&] { return resultOf("cal-1").has_value(); }, 5s));
  EXPECT_EQ(resultOf("cal-1")->state, json::CommandState::acknowledged);
  device.sendCalibrationResult(true);
  ASSERT_TRUE(waitUntil([&] { return resultOf("cal-1")->state == json::CommandState::done; }, 5s));

  json::Command unknown;
  unknown.id = "nobody-1";
  unknown.device = "NO-SUCH-DEVICE";
  unknown.kind = json::CommandKind::zero;
  unknown.timeout_ms = 1000;
  server.sendCommand(unknown);
  ASSERT_TRUE(waitUntil([&] { return resultOf("nobody-1").has_value(); }, 5s));
  EXPECT_EQ(resultOf("nobody-1")->code, "unknown_device");
}

TEST_F(GatewaySystem, WrongTokenIsRetriedNotFatal) {
  ScriptedServer server("other-secret");
  FakeDevice device(devicePath(), kSerial);
  startGateway(server.url());
  ASSERT_TRUE(waitUntil([&] { return server.rejectedHellos() >= 2; }, 10s));
  EXPECT_TRUE(gateway_->running());
  EXPECT_EQ(server.helloCount(), 0u);
  EXPECT_NE(gateway_->logText().find("unauthorized"), std::string::npos);
}

TEST_F(GatewaySystem, HelpAndBadFlags) {
  GatewayProcess help({"--help"}, directory_ / "help.log");
  EXPECT_EQ(help.waitExit(5s), 0);
  std::ifstream in(directory_ / "help.log");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("--outbox_max_bytes"), std::string::npos);
  GatewayProcess bad({"--outbox_sync", "sometimes"}, directory_ / "bad.log");
  EXPECT_EQ(bad.waitExit(5s), 2);
  EXPECT_NE(bad.logText().find("outbox_sync"), std::string::npos);
}

TEST_F(GatewaySystem, TlsToAPlainServerFailsClosedAndRetries) {
  ScriptedServer server;  // speaks plain ws://; a wss:// client must not fall back to it
  FakeDevice device(devicePath(), kSerial);
  startGateway("wss://127.0.0.1:" + std::to_string(server.port()) + "/gateway", {"--connect_timeout", "1000"});
  ASSERT_TRUE(waitUntil([&] { return gateway_->logText().find("TLS handshake") != std::string::npos; }, 10s))
      << gateway_->logText();
  EXPECT_EQ(server.helloCount(), 0u);
  EXPECT_TRUE(gateway_->running());
}

// QEMU's -serial tcp:HOST:PORT,server=on: the device is a TCP server and the gateway connects to it.
TEST_F(GatewaySystem, TcpByteStreamDevice) {
  ScriptedServer server;
  const int listener = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&address), sizeof address), 0);
  socklen_t length = sizeof address;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&address), &length);
  ::listen(listener, 1);
  std::vector<std::string> args = {"--server", server.url(), "--token", "secret", "--device",
                                   "tcp:127.0.0.1:" + std::to_string(ntohs(address.sin_port)), "--outbox",
                                   (directory_ / "outbox.sqlite").string(), "--outbox_sync", "normal",
                                   "--reconnect_min", "50", "--device_retry_min", "50"};
  gateway_ = std::make_unique<GatewayProcess>(args, directory_ / "gateway.log");
  timeval timeout{10, 0};
  ::setsockopt(listener, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  const int connection = ::accept(listener, nullptr, nullptr);
  ASSERT_GE(connection, 0);
  std::vector<std::uint8_t> bytes;
  auto append = [&](const auto& message, std::uint16_t sequence, std::uint64_t time_us) {
    std::uint8_t frame[proto::kMaxFrameSize];
    const std::size_t size = proto::encodeFrame(proto::FrameHeader{1, message.kType, sequence, time_us}, message,
                                                frame, sizeof frame);
    ASSERT_GT(size, 0u);
    bytes.insert(bytes.end(), frame, frame + size);
  };
  proto::Hello hello;
  std::memcpy(hello.serial_number.data(), kSerial, std::strlen(kSerial));
  hello.sample_rate_hz = hello.output_rate_hz = 1000;
  append(hello, 0, 1000);
  for (std::uint16_t frame = 0; frame < 25; ++frame) {
    proto::Measurement measurement;
    measurement.count = 8;
    for (std::size_t i = 0; i < 8; ++i) {
      measurement.samples[i].time_offset_us = static_cast<std::uint32_t>(i * 1000);
      measurement.samples[i].angle_rad = angleOf(frame * 8u + i);
    }
    append(measurement, static_cast<std::uint16_t>(frame + 1), 2000 + frame * 8000u);
  }
  ASSERT_EQ(::send(connection, bytes.data(), bytes.size(), MSG_NOSIGNAL), static_cast<ssize_t>(bytes.size()));
  const bool arrived = waitUntil([&] { return server.uniqueSamples(kSerial) == 200; }, 10s);
  ::close(connection);
  ::close(listener);
  ASSERT_TRUE(arrived) << server.uniqueSamples(kSerial);
  expectExactly(server, 200);
}

}  // namespace
}  // namespace rams::host::test
