// Live fan-out to browsers (subscriptions, slow clients) and command routing to a fake gateway (ack, done, timeout).
#include <map>
#include <set>
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

constexpr int64_t kT0 = 1'765'000'000'000'000'000;

class LiveTest : public ServerFixture {
  void configure(ServerConfig& config) override {
    config.live_queue_messages = 16;
    config.live_max_rate_hz = 10000;  // full-rate live data, so the slow client really falls behind
    config.live_stall_timeout_s = 600;  // the slow client stays (and its queue full) however long ingest takes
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
    if (auto* batches = std::get_if<pj::Live>(&*message)) {
      ASSERT_EQ(batches->batches.size(), 1u);  // dev-2 was sent first but not subscribed
      live = batches->batches[0];
    }
  }
  ASSERT_TRUE(live);
  EXPECT_EQ(live->device, "dev-1");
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
  const auto metrics = get(port_, "/metrics", viewer_token_).body;
  const auto at = metrics.find("\nrams_live_dropped_total ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stoll(metrics.substr(at + 25)), 0) << "the slow browser's oldest live data must have been dropped";
  // What the slow browser costs: its queue holds at most live_queue_messages (16) messages of one live tick each,
  // and a tick holds at most max_samples_per_batch samples of a device (the batches that arrived meanwhile).
  pj::Live largest;
  largest.batches.push_back({"dev-1", 1, {}});
  largest.batches[0].samples =
      makeBatch("dev-1", batches, kT0 + static_cast<int64_t>(batches) * 1'000'000'000, 4096, 100'000).samples;
  const auto largest_bytes = static_cast<int64_t>(pj::serialize(largest).size());
  const auto queued_at = metrics.find("\nrams_live_queued_bytes ");
  ASSERT_NE(queued_at, std::string::npos);
  const int64_t queued = std::stoll(metrics.substr(queued_at + 24));
  EXPECT_GT(queued, largest_bytes / 2) << "the slow browser's queue is full of undelivered data";
  EXPECT_LE(queued, 17 * (largest_bytes + 64)) << "more queued than the bound allows";
  EXPECT_LT(static_cast<double>(queued), 0.1 * static_cast<double>(batches) * static_cast<double>(largest_bytes));
  // Another browser still gets fresh data.
  WsClient fresh(port_, "/ws/live");
  ASSERT_TRUE(fresh.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", batches + 1, kT0 + 1'000'000'000'000, 10)));
  bool got = false;
  for (int i = 0; i < 20 && !got; ++i) {
    auto message = fresh.readMessage(std::chrono::milliseconds(3000));
    if (!message) break;
    got = std::holds_alternative<pj::Live>(*message);
  }
  EXPECT_TRUE(got);
}

class LiveTickTest : public ServerFixture {
  void configure(ServerConfig& config) override { config.live_tick_ms = 300; }
};

// Many devices, few messages: a browser gets at most one live message per tick, holding every device's new samples.
TEST_F(LiveTickTest, OneLiveMessagePerTickCarriesEveryDevice) {
  auto gateway = connectGateway();
  WsClient browser(port_, "/ws/live");
  pj::Subscribe subscribe;
  subscribe.devices = {"*"};
  ASSERT_TRUE(browser.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const int devices = 8;
  for (int d = 0; d < devices; ++d) ASSERT_TRUE(gateway->send(makeBatch("dev-" + std::to_string(d), 1, kT0, 10, 10'000'000)));
  std::map<std::string, size_t> samples;
  std::vector<std::chrono::steady_clock::time_point> arrivals;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (samples.size() < static_cast<size_t>(devices) && std::chrono::steady_clock::now() < deadline) {
    auto message = browser.readMessage(std::chrono::milliseconds(2000));
    if (!message) break;
    if (auto* live = std::get_if<pj::Live>(&*message)) {
      arrivals.push_back(std::chrono::steady_clock::now());
      for (const auto& batch : live->batches) samples[batch.device] += batch.samples.size();
    }
  }
  ASSERT_EQ(samples.size(), static_cast<size_t>(devices));
  for (const auto& [device, count] : samples) EXPECT_EQ(count, 10u) << device;
  // The first batch after a quiet time goes out at once; the others wait for the tick (a tick boundary may fall
  // between the sends once more).
  EXPECT_LE(arrivals.size(), 3u);
  for (size_t i = 1; i < arrivals.size(); ++i) {
    EXPECT_GE(arrivals[i] - arrivals[i - 1], std::chrono::milliseconds(250)) << "two live messages within one tick";
  }
}

class LiveRateTest : public ServerFixture {
  void configure(ServerConfig& config) override { config.live_max_rate_hz = 100; }
};

// Collects live samples of one device until none has arrived for a while.
std::vector<int64_t> liveTimes(WsClient& browser, uint32_t& decimation) {
  std::vector<int64_t> times;
  while (auto message = browser.readMessage(std::chrono::milliseconds(1500))) {
    if (auto* live = std::get_if<pj::Live>(&*message)) {
      for (const auto& batch : live->batches) {
        times.insert(times.end(), batch.samples.t_ns.begin(), batch.samples.t_ns.end());
        decimation = batch.decimation;
      }
    }
  }
  return times;
}

TEST_F(LiveRateTest, EachBrowserGetsItsOwnRateCappedByTheServerAndTheLatestSamplePerInterval) {
  auto gateway = connectGateway();
  WsClient slow(port_, "/ws/live"), capped(port_, "/ws/live"), plain(port_, "/ws/live");
  pj::Subscribe subscribe;
  subscribe.devices = {"dev-1"};
  subscribe.max_rate_hz = 25;
  ASSERT_TRUE(slow.send(subscribe));
  subscribe.max_rate_hz = 5000;  // above --live-max-rate: capped at 100 Hz
  ASSERT_TRUE(capped.send(subscribe));
  subscribe.max_rate_hz = 0;  // server default
  ASSERT_TRUE(plain.send(subscribe));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  // 2 s of a 1 kHz device in 50 ms batches.
  for (uint64_t seq = 1; seq <= 40; ++seq) {
    ASSERT_TRUE(gateway->send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq - 1) * 50'000'000, 50)));
  }
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 40));
  uint32_t slow_decimation = 0, capped_decimation = 0, plain_decimation = 0;
  const auto slow_times = liveTimes(slow, slow_decimation);
  const auto capped_times = liveTimes(capped, capped_decimation);
  const auto plain_times = liveTimes(plain, plain_decimation);
  // 25 Hz: one sample per 40 ms interval; a batch is 50 ms, so each interval's latest sample in its first batch.
  EXPECT_GE(slow_times.size(), 49u);
  EXPECT_LE(slow_times.size(), 51u);
  EXPECT_EQ(slow_decimation, 40u);
  EXPECT_GE(capped_times.size(), 199u);
  EXPECT_LE(capped_times.size(), 201u);
  EXPECT_EQ(capped_decimation, 10u);
  EXPECT_EQ(plain_times.size(), capped_times.size());
  std::set<int64_t> intervals;
  for (size_t i = 0; i < slow_times.size(); ++i) {
    intervals.insert(slow_times[i] / 40'000'000);
    if (i > 0) {
      EXPECT_GT(slow_times[i], slow_times[i - 1]);
    }
  }
  EXPECT_EQ(intervals.size(), slow_times.size()) << "at most one sample per interval";
  // Intervals that lie inside one batch (2 of every 5 here) get their last sample, 1 ms before the interval ends;
  // the others get the latest sample of the batch that reached them first.
  size_t latest = 0;
  for (const int64_t t : slow_times) latest += (t % 40'000'000) == 39'000'000 ? 1 : 0;
  EXPECT_EQ(latest, 20u);
  // The newest sample of the stream reaches every browser.
  const int64_t last = kT0 + 40 * 50'000'000 - 1'000'000;
  EXPECT_EQ(slow_times.back(), last);
  EXPECT_EQ(capped_times.back(), last);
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

  auto posted = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/calibrate",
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
  calibration.state = pj::CalibrationState::applied;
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

  // The device list shows the new axis at once (it used to stay null until the next device_hello).
  const auto devices = get(port_, "/api/v1/devices").parsed()["devices"];
  ASSERT_EQ(devices.size(), 1u);
  EXPECT_EQ(devices[0]["info"]["axis"], json::array({1.0, 0.0, 0.0}));
  EXPECT_EQ(devices[0]["info"]["calibration"]["triggered_by"], "alice");

  std::vector<pj::CommandPhase> phases;
  bool saw_calibration = false;
  bool saw_axis_update = false;
  for (int i = 0; i < 20; ++i) {
    auto message = browser.readMessage(std::chrono::milliseconds(1500));
    if (!message) break;
    if (auto* update = std::get_if<pj::CommandUpdate>(&*message)) phases.push_back(update->phase);
    if (std::holds_alternative<pj::CalibrationResult>(*message)) saw_calibration = true;
    if (auto* update = std::get_if<pj::DeviceUpdate>(&*message); update && update->axis) {
      saw_axis_update = *update->axis == std::array<double, 3>{1, 0, 0};
    }
  }
  EXPECT_EQ(phases, (std::vector<pj::CommandPhase>{pj::CommandPhase::pending, pj::CommandPhase::sent,
                                                   pj::CommandPhase::acknowledged, pj::CommandPhase::done}));
  EXPECT_TRUE(saw_calibration);
  EXPECT_TRUE(saw_axis_update) << "a device_update with the new axis is pushed live";
}

TEST_F(CommandTest, UnansweredCommandTimesOutAndOfflineDeviceFails) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 1)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  auto posted = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/zero", R"({"timeout_ms":200})", operator_token_);
  ASSERT_EQ(posted.status, 202u);
  const int64_t id = posted.parsed()["id"].get<int64_t>();
  EXPECT_EQ(waitCommandState(port_, id, "timed_out", std::chrono::seconds(10))["state"], "timed_out");
  gateway.reset();  // the device's gateway goes away
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto offline = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/zero", "{}", operator_token_);
  ASSERT_EQ(offline.status, 202u);
  const auto failed = waitCommandState(port_, offline.parsed()["id"].get<int64_t>(), "failed", std::chrono::seconds(5));
  EXPECT_EQ(failed["state"], "failed");
  EXPECT_EQ(failed["code"], "device_offline");
}

}  // namespace
}  // namespace rams::server::testing
