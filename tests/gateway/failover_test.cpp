// The real rams-gateway given several servers (--server A,B,...): it moves to the next one after a failure,
// in order and wrapping, without losing or duplicating a batch (the outbox resends what was not acknowledged, the
// new server's welcome trims what it already holds).
#include <gtest/gtest.h>

#include <algorithm>

#include "gateway_system.hpp"

namespace rams::host::test {
namespace {

using namespace std::chrono_literals;

class GatewayFailover : public GatewaySystem {
 protected:
  nlohmann::json uplink() {
    const auto s = status();
    return s.contains("uplink") ? s["uplink"] : nlohmann::json::object();
  }
  bool connectedTo(const ScriptedServer& server) {
    const auto u = uplink();
    return u.value("state", "") == "connected" && u.value("url", "") == server.url();
  }
  std::int64_t lastAckSeq() { return deviceValue("last_ack_seq"); }
};

// The first server dies mid-stream with batches unacknowledged; its successor's welcome says it holds part of them
// (a shared store committed them, the acks died with the first server).
TEST_F(GatewayFailover, FirstDiesMidStreamTheSecondGetsTheRestAndItsWelcomeTrims) {
  ScriptedServer first, second;
  FakeDevice device(devicePath(), kSerial);
  startGateway(first.url() + "," + second.url());
  ASSERT_TRUE(waitUntil([&] { return connectedTo(first); }, 10s)) << status().dump();
  device.sendMeasurements(400);
  ASSERT_TRUE(waitUntil([&] { return first.uniqueSamples(kSerial) == 400 && outboxValue("measurements") == 0; }, 10s));
  const auto acked = static_cast<std::uint64_t>(lastAckSeq());
  first.setAcking(false);
  for (int i = 0; i < 8; ++i) {
    device.sendMeasurements(50);
    std::this_thread::sleep_for(30ms);
  }
  ASSERT_TRUE(waitUntil([&] { return first.uniqueSamples(kSerial) == 800; }, 10s)) << first.uniqueSamples(kSerial);
  ASSERT_EQ(outboxValue("measurements"), 400) << "the unacknowledged batches must still be in the outbox";
  const auto stored = first.seqsInFirstArrivalOrder(kSerial).back();
  ASSERT_GT(stored, acked + 1);
  const std::uint64_t shared = (acked + stored) / 2;  // committed by the shared store before the crash
  second.setCommitted(kSerial, shared);
  first.stop();  // abrupt: sockets closed, like a kill -9
  ASSERT_TRUE(waitUntil([&] { return connectedTo(second); }, 5s)) << status().dump();
  device.sendMeasurements(200);
  // What the first server holds up to the shared commit, and everything the second received, is every sample
  // exactly once, in order: nothing the welcome trimmed was sent again, nothing unacknowledged was lost.
  auto all = first.sampleIndices(kSerial, shared);
  ASSERT_TRUE(waitUntil([&] { return second.uniqueSamples(kSerial) >= 1000 - all.size(); }, 10s))
      << second.uniqueSamples(kSerial) << " " << status().dump();
  ASSERT_TRUE(waitUntil([&] { return outboxValue("measurements") == 0; }, 10s)) << status().dump();
  const auto rest = second.sampleIndices(kSerial);
  all.insert(all.end(), rest.begin(), rest.end());
  std::vector<std::uint64_t> expected(1000);
  std::iota(expected.begin(), expected.end(), 0);
  EXPECT_EQ(all, expected);
  const auto seqs = second.seqsInFirstArrivalOrder(kSerial);
  ASSERT_FALSE(seqs.empty());
  EXPECT_EQ(seqs.front(), shared + 1) << "the welcome's committed seq was not trimmed";
  for (std::size_t i = 1; i < seqs.size(); ++i) ASSERT_EQ(seqs[i], seqs[i - 1] + 1) << "seq order broken at " << i;
  EXPECT_EQ(second.duplicateBatches(), 0u);
  const auto u = uplink();
  EXPECT_EQ(u.value("failovers", 0), 1);
  EXPECT_EQ(u["servers"], nlohmann::json::array({first.url(), second.url()}));
  EXPECT_NE(gateway_->logText().find("switching to server " + second.url() + " after: "), std::string::npos)
      << gateway_->logText();
  const std::string metrics = httpGet(status_port_, "/metrics");
  EXPECT_NE(metrics.find("rams_gateway_uplink_server{url=\"" + second.url() + "\"} 1"), std::string::npos) << metrics;
  EXPECT_NE(metrics.find("rams_gateway_uplink_failovers_total 1"), std::string::npos) << metrics;
  EXPECT_EQ(gateway_->terminate(), 0);
}

// Order: a dead port, then a server that refuses the token, then one that takes the gateway. Wrap: when the last
// one goes down, the first (now up) is next.
TEST_F(GatewayFailover, ServersAreTriedInOrderAndTheListWraps) {
  ScriptedServer dead;
  dead.stop();  // the port is known but nobody listens
  ScriptedServer refusing("other-secret");
  ScriptedServer last;
  FakeDevice device(devicePath(), kSerial);
  startGateway(dead.url() + "," + refusing.url() + "," + last.url());
  ASSERT_TRUE(waitUntil([&] { return connectedTo(last); }, 10s)) << status().dump();
  EXPECT_EQ(refusing.rejectedHellos(), 1u);
  EXPECT_EQ(uplink().value("failovers", 0), 2) << "first round: dead -> refusing -> last";
  device.sendMeasurements(300);
  ASSERT_TRUE(waitUntil([&] { return last.uniqueSamples(kSerial) == 300 && outboxValue("measurements") == 0; }, 10s));
  dead.start();
  dead.setCommitted(kSerial, last.seqsInFirstArrivalOrder(kSerial).back());  // it shares the last one's store
  last.stop();
  ASSERT_TRUE(waitUntil([&] { return connectedTo(dead); }, 5s)) << status().dump();
  EXPECT_EQ(uplink().value("failovers", 0), 3) << "last -> first (wrapped)";
  device.sendMeasurements(300);
  ASSERT_TRUE(waitUntil([&] { return dead.uniqueSamples(kSerial) == 300; }, 10s)) << dead.uniqueSamples(kSerial);
  auto all = last.sampleIndices(kSerial);
  const auto rest = dead.sampleIndices(kSerial);
  all.insert(all.end(), rest.begin(), rest.end());
  std::vector<std::uint64_t> expected(600);
  std::iota(expected.begin(), expected.end(), 0);
  EXPECT_EQ(all, expected);
  EXPECT_EQ(refusing.helloCount(), 0u);
}

// GIVEN batches acknowledged and deleted from the outbox, WHEN the next server's welcome says its database holds
// the device only up to a seq below them (restored from an older backup, an asynchronous replica promoted),
// THEN those seqs go again as empty batches after one batches_lost event, and the rest is stored in order:
// without that, the server would refuse the oldest stored batch as one after a gap, on every connection.
TEST_F(GatewayFailover, ASecondServerWhoseDatabaseLostAcknowledgedBatchesGetsThemEmptyThenTheRest) {
  ScriptedServer first, second;
  FakeDevice device(devicePath(), kSerial);
  startGateway(first.url() + "," + second.url());
  ASSERT_TRUE(waitUntil([&] { return connectedTo(first); }, 10s)) << status().dump();
  for (int i = 0; i < 8; ++i) {  // several batches
    device.sendMeasurements(50);
    std::this_thread::sleep_for(60ms);
  }
  ASSERT_TRUE(waitUntil([&] { return first.uniqueSamples(kSerial) == 400 && outboxValue("measurements") == 0; }, 10s));
  const auto acked = static_cast<std::uint64_t>(lastAckSeq());
  ASSERT_GE(acked, 2u);
  const std::uint64_t kept = acked / 2;  // what the second server's database still holds
  second.setCommitted(kSerial, kept);
  first.stop();
  ASSERT_TRUE(waitUntil([&] { return connectedTo(second); }, 5s)) << status().dump();
  device.sendMeasurements(200);
  ASSERT_TRUE(waitUntil([&] { return second.uniqueSamples(kSerial) == 200 && outboxValue("measurements") == 0; }, 10s))
      << second.uniqueSamples(kSerial) << " " << status().dump();

  const auto seqs = second.seqsInFirstArrivalOrder(kSerial);
  ASSERT_FALSE(seqs.empty());
  EXPECT_EQ(seqs.front(), kept + 1) << "the lost seqs were not sent again";
  for (std::size_t i = 1; i < seqs.size(); ++i) ASSERT_EQ(seqs[i], seqs[i - 1] + 1) << "seq order broken at " << i;
  EXPECT_TRUE(second.sampleIndices(kSerial, acked).empty()) << "the lost batches must go again empty";
  std::vector<std::uint64_t> rest(200);
  std::iota(rest.begin(), rest.end(), 400);
  EXPECT_EQ(second.sampleIndices(kSerial), rest);
  const auto lost = [&] {
    std::vector<proto::json::Event> found;
    for (const auto& event : second.events())
      if (event.kind == proto::json::EventKind::batches_lost) found.push_back(event);
    return found;
  };
  ASSERT_EQ(lost().size(), 1u);
  EXPECT_EQ(lost()[0].count, acked - kept);
  EXPECT_EQ(lost()[0].code, "not_in_server_database");
  const std::string range = acked - kept == 1 ? "batch " + std::to_string(acked) + " was"
                                              : "batches " + std::to_string(kept + 1) + ".." + std::to_string(acked) + " were";
  EXPECT_NE(lost()[0].message.find(range + " acknowledged"), std::string::npos) << lost()[0].message;
  EXPECT_NE(gateway_->logText().find("only up to seq " + std::to_string(kept)), std::string::npos)
      << gateway_->logText();

  // A reconnect to a server that holds everything reports nothing more.
  second.stop();
  second.start();
  ASSERT_TRUE(waitUntil([&] { return connectedTo(second) && uplink().value("connects", 0) >= 3; }, 10s))
      << status().dump();
  device.sendMeasurements(50);
  ASSERT_TRUE(waitUntil([&] { return second.uniqueSamples(kSerial) == 250 && outboxValue("measurements") == 0; }, 10s));
  EXPECT_EQ(lost().size(), 1u);
  EXPECT_EQ(gateway_->terminate(), 0);
}

// Servers that all refuse to store (below their disk reserve) welcome the gateway, then send an error for its
// batch: each welcome must not reset the backoff, or the gateway would hop between them without ever waiting.
TEST_F(GatewayFailover, ServersThatAllRefuseToStoreAreVisitedWithBackoff) {
  ScriptedServer a, b;
  a.setRefusingStorage(true);
  b.setRefusingStorage(true);
  FakeDevice device(devicePath(), kSerial);
  startGateway(a.url() + "," + b.url(), {"--reconnect_min", "100", "--reconnect_max", "1000"});
  ASSERT_TRUE(waitUntil([&] { return a.helloCount() > 0; }, 10s));
  device.sendMeasurements(100);
  std::this_thread::sleep_for(4s);
  // With a welcome resetting the backoff: a round every ~100 ms, about 80 hellos in 4 s. With the backoff growing
  // per round (100, 200, 400, 800, 1000 ms ceilings, full jitter): about 15 at most.
  const auto hellos = a.helloCount() + b.helloCount();
  EXPECT_GE(hellos, 4u);
  EXPECT_LE(hellos, 30u);
  EXPECT_GE(b.helloCount(), 1u) << "a refusing server is left for the next one at once";
  // The second stores again: its first ack ends the backoff, and everything arrives there.
  b.setRefusingStorage(false);
  ASSERT_TRUE(waitUntil([&] { return b.uniqueSamples(kSerial) == 100 && outboxValue("measurements") == 0; }, 10s))
      << status().dump();
  EXPECT_EQ(b.duplicateBatches(), 0u);
}

}  // namespace
}  // namespace rams::host::test
