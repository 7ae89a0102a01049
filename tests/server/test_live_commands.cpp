// Live fan-out to browsers (subscriptions, slow clients) and command routing to a fake gateway (ack, done, timeout).
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class LiveTest : public ServerFixture {
  void configure(ServerConfig& config) override {
    config.live_queue_messages = 16;
    config.live_max_rate_hz = 10000;  // full-rate live data, so the slow client really falls behind
  }
};

TEST_F(LiveTest, SubscribedBrowserReceivesLiveBatchesOfItsDevicesOnly) {
  auto gateway = connectGateway();
  WsClient browser(port_, "/ws/live");
  ASSERT_TRUE(browser.connected());
  pj::Subscribe subscribe;
  subscribe.devices = {"dev-1"};
  ASSERT_TRUE(browser.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_TRUE(gateway->send(makeBatch("dev-2", 1, kT0, 10, 10'000'000)));
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10, 10'000'000)));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  std::optional<pj::LiveBatch> live;
  while (!live && std::chrono::steady_clock::now() < deadline) {
    auto message = browser.readMessage(std::chrono::milliseconds(2000));
    if (!message) break;
    if (auto* batch = std::get_if<pj::LiveBatch>(&*message)) live = *batch;
  }
  ASSERT_TRUE(live);
  EXPECT_EQ(live->device, "dev-1");  // dev-2 was sent first but not subscribed
  EXPECT_EQ(live->samples.size(), 10u);  // 100 Hz source: no decimation
  EXPECT_EQ(live->samples.t_ns[0], kT0);
}

TEST_F(LiveTest, SlowBrowserDoesNotBlockIngestAndItsQueueStaysBounded) {
  auto gateway = connectGateway();
  WsClient slow(port_, "/ws/live");  // subscribes, then never reads
  pj::Subscribe subscribe;
  subscribe.devices = {"*"};
  ASSERT_TRUE(slow.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // ~40 MB of live data towards a client that does not read: far more than socket buffers hold.
  const uint64_t batches = 400;
  for (uint64_t seq = 1; seq <= batches; ++seq) {
    ASSERT_TRUE(gateway->send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq) * 1'000'000'000, 2000, 100'000)));
  }
  ASSERT_TRUE(waitAck(*gateway, "dev-1", batches, std::chrono::milliseconds(60000)));
  EXPECT_EQ(storedRows("dev-1"), static_cast<int64_t>(batches * 2000));
  const auto metrics = get(port_, "/metrics").body;
  const auto at = metrics.find("\nrams_live_dropped_total ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stoll(metrics.substr(at + 25)), 0) << "the slow browser's oldest live data must have been dropped";
  // Another browser still gets fresh data.
  WsClient fresh(port_, "/ws/live");
  ASSERT_TRUE(fresh.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", batches + 1, kT0 + 1'000'000'000'000, 10)));
  bool got = false;
  for (int i = 0; i < 20 && !got; ++i) {
    auto message = fresh.readMessage(std::chrono::milliseconds(3000));
    if (!message) break;
    got = std::holds_alternative<pj::LiveBatch>(*message);
  }
  EXPECT_TRUE(got);
}

class CommandTest : public ServerFixture {};

json waitCommandState(uint16_t port, int64_t id, const std::string& state, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json command;
  while (std::chrono::steady_clock::now() < deadline) {
    command = get(port, "/api/v1/commands/" + std::to_string(id)).parsed();
    if (command.value("state", "") == state) return command;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return command;
}

TEST_F(CommandTest, CommandIsRoutedToTheGatewayAndItsResultsArePushedLive) {
  auto gateway = connectGateway();
  pj::DeviceHello hello;
  hello.device = "dev-1";
  hello.firmware_version = "1";
  hello.sample_rate_hz = 1000;
  hello.output_rate_hz = 100;
  ASSERT_TRUE(gateway->send(hello));
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 1)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  WsClient browser(port_, "/ws/live");
  pj::Subscribe subscribe;
  subscribe.devices = {"dev-1"};
  ASSERT_TRUE(browser.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));

  auto posted = httpRequest(port_, http::verb::post, "/api/v1/devices/dev-1/commands/calibrate",
                            R"({"args":{},"timeout_ms":20000})", operator_token_);
  ASSERT_EQ(posted.status, 202u) << posted.body;
  const int64_t id = posted.parsed()["id"].get<int64_t>();
  std::optional<pj::Command> command;
  for (int i = 0; i < 10 && !command; ++i) {
    auto message = gateway->readMessage();
    ASSERT_TRUE(message);
    if (auto* c = std::get_if<pj::Command>(&*message)) command = *c;
  }
  ASSERT_TRUE(command);
  EXPECT_EQ(command->id, std::to_string(id));
  EXPECT_EQ(command->kind, pj::CommandKind::calibrate);
  EXPECT_EQ(command->timeout_ms, 20000u);
  EXPECT_EQ(waitCommandState(port_, id, "sent", std::chrono::seconds(5))["state"], "sent");

  pj::CommandResult result{command->id, "dev-1", pj::CommandState::acknowledged, "ok", ""};
  ASSERT_TRUE(gateway->send(result));
  EXPECT_EQ(waitCommandState(port_, id, "acknowledged", std::chrono::seconds(5))["state"], "acknowledged");
  pj::CalibrationResult calibration;
  calibration.device = "dev-1";
  calibration.command_id = command->id;
  calibration.accepted = true;
  calibration.reason = "none";
  calibration.axis = {1, 0, 0};
  ASSERT_TRUE(gateway->send(calibration));
  result.state = pj::CommandState::done;
  ASSERT_TRUE(gateway->send(result));
  const auto done = waitCommandState(port_, id, "done", std::chrono::seconds(5));
  EXPECT_EQ(done["state"], "done");
  EXPECT_EQ(done["requested_by"], "alice");
  const auto calibrations = get(port_, "/api/v1/devices/dev-1/calibrations").parsed()["calibrations"];
  ASSERT_EQ(calibrations.size(), 1u);
  EXPECT_EQ(calibrations[0]["triggered_by"], "alice");
  EXPECT_EQ(calibrations[0]["command_id"], id);

  std::vector<pj::CommandPhase> phases;
  bool saw_calibration = false;
  for (int i = 0; i < 20; ++i) {
    auto message = browser.readMessage(std::chrono::milliseconds(1500));
    if (!message) break;
    if (auto* update = std::get_if<pj::CommandUpdate>(&*message)) phases.push_back(update->phase);
    if (std::holds_alternative<pj::CalibrationResult>(*message)) saw_calibration = true;
  }
  EXPECT_EQ(phases, (std::vector<pj::CommandPhase>{pj::CommandPhase::pending, pj::CommandPhase::sent,
                                                   pj::CommandPhase::acknowledged, pj::CommandPhase::done}));
  EXPECT_TRUE(saw_calibration);
}

TEST_F(CommandTest, UnansweredCommandTimesOutAndOfflineDeviceFails) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 1)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  auto posted = httpRequest(port_, http::verb::post, "/api/v1/devices/dev-1/commands/zero", R"({"timeout_ms":200})", operator_token_);
  ASSERT_EQ(posted.status, 202u);
  const int64_t id = posted.parsed()["id"].get<int64_t>();
  EXPECT_EQ(waitCommandState(port_, id, "timed_out", std::chrono::seconds(10))["state"], "timed_out");
  gateway.reset();  // the device's gateway goes away
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto offline = httpRequest(port_, http::verb::post, "/api/v1/devices/dev-1/commands/zero", "{}", operator_token_);
  ASSERT_EQ(offline.status, 202u);
  const auto failed = waitCommandState(port_, offline.parsed()["id"].get<int64_t>(), "failed", std::chrono::seconds(5));
  EXPECT_EQ(failed["state"], "failed");
  EXPECT_EQ(failed["code"], "device_offline");
}

}  // namespace
}  // namespace rams::server::testing
