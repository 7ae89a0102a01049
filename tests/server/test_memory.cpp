// Memory in bytes: live queues bounded per browser and in total, browsers that take nothing cut with a close
// reason, history queries capped in points and in response bytes.
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

double metricValue(const std::string& text, const std::string& name) {
  const std::string key = "\n" + name + " ";
  const auto at = text.find(key);
  if (at == std::string::npos) return -1;
  return std::stod(text.substr(at + key.size()));
}

class LiveBytesTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override {
    config.live_queue_messages = 100'000;  // only the byte budgets bound the queues here
    config.live_queue_bytes = 1u << 20;
    config.live_total_bytes = 3u << 19;  // 1.5 MiB: less than two browsers' shares
    config.live_max_rate_hz = 10'000;    // full-rate live data
    config.live_stall_timeout_s = 600;   // not cut in this test
  }
  std::string metrics() { return httpRequest(port_, "GET", "/metrics", "", admin_token_, 10s).body; }
  // Sends batches of 2000 samples (about 100 KB of live data each) and waits for their acks.
  void flood(WsClient& gateway, uint64_t first, uint64_t count) {
    for (uint64_t seq = first; seq < first + count; ++seq) {
      ASSERT_TRUE(gateway.send(makeBatch("dev-1", seq, kT0 + static_cast<int64_t>(seq) * 1'000'000'000, 2000, 100'000)));
    }
    ASSERT_TRUE(waitAck(gateway, "dev-1", first + count - 1, 60000ms));
  }
};

TEST_F(LiveBytesTest, QueuesOfBrowsersThatDoNotReadStayWithinTheirByteBudgets) {
  auto gateway = connectGateway();
  pj::Subscribe all;
  all.devices = {"*"};
  WsClient slow_a(port_, "/ws/live?token=" + viewer_token_);
  WsClient slow_b(port_, "/ws/live?token=" + viewer_token_);
  ASSERT_TRUE(slow_a.send(all));
  ASSERT_TRUE(slow_b.send(all));
  std::this_thread::sleep_for(200ms);
  flood(*gateway, 1, 300);  // ~30 MB of live data per browser, far more than socket buffers hold
  std::this_thread::sleep_for(300ms);
  const auto text = metrics();
  const double queued = metricValue(text, "rams_live_queued_bytes");
  EXPECT_GT(queued, 512 * 1024) << "the browsers' queues are full of undelivered data";
  EXPECT_LE(queued, 3 << 19) << "over --live-total-bytes";
  EXPECT_GT(metricValue(text, "rams_live_dropped_total"), 0);
  EXPECT_EQ(metricValue(text, "rams_live_browsers_cut_total"), 0);
  EXPECT_EQ(storedRows("dev-1"), 300 * 2000);  // ingest never waited for them
}

class LiveStallTest : public LiveBytesTest {
 protected:
  void configure(ServerConfig& config) override {
    LiveBytesTest::configure(config);
    config.live_stall_timeout_s = 2;
  }
};

TEST_F(LiveStallTest, ABrowserThatTakesNothingIsCutWithAReasonAndItsQueueFreed) {
  auto gateway = connectGateway();
  pj::Subscribe all;
  all.devices = {"*"};
  WsClient slow(port_, "/ws/live?token=" + viewer_token_);
  ASSERT_TRUE(slow.send(all));
  std::this_thread::sleep_for(200ms);
  uint64_t seq = 1;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (metricValue(metrics(), "rams_live_browsers_cut_total") < 1 && std::chrono::steady_clock::now() < deadline) {
    flood(*gateway, seq, 20);
    seq += 20;
  }
  ASSERT_EQ(metricValue(metrics(), "rams_live_browsers_cut_total"), 1);
  // Reading again now lets the close frame out behind what was in flight: it says why.
  while (slow.read(5000ms)) {
  }
  EXPECT_EQ(slow.closeCode(), 1008u);
  EXPECT_NE(slow.closeReason().find("too slow"), std::string::npos) << slow.closeReason();
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(metricValue(metrics(), "rams_live_queued_bytes"), 0);
  EXPECT_EQ(metricValue(metrics(), "rams_browsers_connected"), 0);
}

class QueryCapTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override { config.max_response_bytes = 64 * 1024; }
};

TEST_F(QueryCapTest, MaxPointsIsCappedAndAnAnswerOverTheByteLimitIsRefused) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 3000)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  const std::string base = "/api/v1/devices/dev-1/measurements?from_ns=0&to_ns=4000000000000000000&max_points=";
  auto over = get(port_, base + "20001", viewer_token_);
  EXPECT_EQ(over.status, 400u);
  EXPECT_EQ(over.parsed()["code"], "bad_parameter");
  EXPECT_NE(over.body.find("[4, 20000]"), std::string::npos) << over.body;
  auto big = get(port_, base + "20000", viewer_token_);  // 3000 raw rows: about 170 KB of JSON
  EXPECT_EQ(big.status, 400u);
  EXPECT_EQ(big.parsed()["code"], "too_large");
  EXPECT_NE(big.body.find("--max-response-bytes 65536"), std::string::npos) << big.body;
  auto small = get(port_, base + "200", viewer_token_);
  EXPECT_EQ(small.status, 200u);
  EXPECT_TRUE(small.parsed()["series"][0]["downsampled"].get<bool>());
}

}  // namespace
}  // namespace rams::server::testing
