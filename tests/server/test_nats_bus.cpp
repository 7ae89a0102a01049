// The bus to other instances (nats_bus.hpp) against a real NATS cluster of the test's own (nats_cluster.sh): what
// one instance publishes reaches another's handler on the io_context, never its own, and a receiver whose
// io_context does not keep up keeps at most NatsBus::kQueueMessages, dropping and counting the rest. Durable
// messages (JetStream) carry their headers, are stored once per message id, and arrive in order. (A consumer
// made again after the loss of a node: ctest e2e.instances.shared-database.)
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "nats_bus.hpp"
#include "rams/server/log.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream list(text);
  for (std::string item; std::getline(list, item, ',');) out.push_back(item);
  return out;
}

class NatsBusTest : public ::testing::Test {
 protected:
  NatsBusTest() {
    setLogLevel("warn");
    cluster_ = (dir_.path() / "nats").string();
    // Owned by this process: a test that crashes does not leave the nodes running.
    const std::string start = "NATS_CLUSTER_OWNER_PID=" + std::to_string(::getpid()) + " " + RAMS_NATS_CLUSTER_SCRIPT +
                              " start " + cluster_ + " > /dev/null";
    if (std::system(start.c_str()) != 0) throw std::runtime_error("nats_cluster.sh start failed");
    std::ifstream in(cluster_ + "/urls");
    std::string urls;
    std::getline(in, urls);
    urls_ = split(urls);
  }
  ~NatsBusTest() override {
    const std::string stop = std::string(RAMS_NATS_CLUSTER_SCRIPT) + " stop " + cluster_;
    if (std::system(stop.c_str()) != 0) ADD_FAILURE() << "nats_cluster.sh stop failed";
  }
  // Waits (bounded) until predicate() holds; false on timeout.
  template <class F>
  static bool eventually(F predicate, std::chrono::seconds timeout = std::chrono::seconds(10)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (!predicate()) {
      if (std::chrono::steady_clock::now() > deadline) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }

  TempDir dir_;
  std::string cluster_;
  std::vector<std::string> urls_;
};

TEST_F(NatsBusTest, AnotherInstancesMessagesReachTheHandlerNeverOurOwn) {
  net::io_context io;
  auto work = net::make_work_guard(io);  // run_for runs its whole time, also while no message waits
  NatsBus a(io, urls_, "instance-a"), b(io, urls_, "instance-b");
  std::vector<NatsBus::Message> at_a, at_b;
  a.subscribe("test.>", [&](const NatsBus::Message& m) { at_a.push_back(m); return std::string(); });
  b.subscribe("test.>", [&](const NatsBus::Message& m) {
    at_b.push_back(m);
    return m.data == "bad" ? std::string("not understood") : std::string();
  });
  a.start();
  b.start();
  ASSERT_TRUE(eventually([&] { return a.stats().connected == 1 && b.stats().connected == 1; }));
  // A publish before the receiver's subscription reached every node may be lost: publish until one arrives.
  ASSERT_TRUE(eventually([&] {
    a.publish("test.ping", "ping");
    io.run_for(std::chrono::milliseconds(20));
    return !at_b.empty();
  }));
  at_b.clear();
  ASSERT_TRUE(a.publish("test.dev-1", "hello"));
  ASSERT_TRUE(a.publish("test.dev-1", "bad"));
  ASSERT_TRUE(eventually([&] {
    io.run_for(std::chrono::milliseconds(10));
    return at_b.size() >= 2;
  }));
  EXPECT_EQ(at_b[0].subject, "test.dev-1");
  EXPECT_EQ(at_b[0].data, "hello");
  EXPECT_EQ(at_b[0].origin, "instance-a");
  EXPECT_EQ(b.stats().refused, 1u);
  EXPECT_TRUE(at_a.empty());  // an instance never gets its own messages
  a.close(std::chrono::milliseconds(1000));
  b.close(std::chrono::milliseconds(1000));
  EXPECT_FALSE(a.publish("test.dev-1", "after close"));
  EXPECT_EQ(a.stats().publish_failed, 0u);  // closing is not a failure
}

TEST_F(NatsBusTest, AReceiverThatDoesNotKeepUpDropsAndCountsPastItsQueue) {
  net::io_context io_a, io_b;
  auto work = net::make_work_guard(io_b);
  NatsBus a(io_a, urls_, "instance-a"), b(io_b, urls_, "instance-b");
  size_t handled = 0;
  b.subscribe("flood", [&](const NatsBus::Message&) {
    ++handled;
    return std::string();
  });
  a.start();
  b.start();
  ASSERT_TRUE(eventually([&] { return a.stats().connected == 1 && b.stats().connected == 1; }));
  ASSERT_TRUE(eventually([&] {  // the subscription is on every node once one message arrives
    a.publish("flood", "x");
    io_b.run_for(std::chrono::milliseconds(20));
    return handled > 0;
  }));
  io_b.run_for(std::chrono::milliseconds(300));  // the rest of the warm-up
  handled = 0;
  const auto before = b.stats().received.load();
  // io_b does not run: every message waits in the bus' queue, which holds kQueueMessages.
  const size_t sent = NatsBus::kQueueMessages + 1000;
  for (size_t i = 0; i < sent; ++i) ASSERT_TRUE(a.publish("flood", std::to_string(i)));
  ASSERT_TRUE(eventually([&] { return b.stats().dropped == 1000; })) << "dropped " << b.stats().dropped;
  io_b.run_for(std::chrono::milliseconds(500));
  EXPECT_EQ(handled, NatsBus::kQueueMessages);
  EXPECT_EQ(b.stats().received - before, NatsBus::kQueueMessages);
  EXPECT_EQ(b.stats().dropped, 1000u);
}

TEST_F(NatsBusTest, DurableMessagesAreStoredOnceAndDeliveredInOrderWithTheirHeaders) {
  net::io_context io_a, io_b;
  auto work_a = net::make_work_guard(io_a);
  auto work_b = net::make_work_guard(io_b);
  NatsBus a(io_a, urls_, "instance-a"), b(io_b, urls_, "instance-b");
  DurableStream stream;
  stream.name = "TEST_DURABLE";
  stream.subjects = "durable.>";
  stream.max_age = std::chrono::seconds(60);
  a.durableStream(stream);
  b.durableStream(stream);
  std::vector<NatsBus::Message> at_a, at_b;
  a.subscribeDurable("durable.>", [&](const NatsBus::Message& m) { at_a.push_back(m); return std::string(); });
  b.subscribeDurable("durable.>", [&](const NatsBus::Message& m) { at_b.push_back(m); return std::string(); });
  // GIVEN both set up (a publish before that is refused, not lost silently)
  a.start();
  b.start();
  EXPECT_FALSE(a.publishDurable("durable.dev-1", "too early", {}, "m-0"));
  ASSERT_TRUE(eventually([&] {
    io_a.run_for(std::chrono::milliseconds(20));
    io_b.run_for(std::chrono::milliseconds(20));
    return a.durableReady() && b.durableReady();
  }));
  // WHEN a publishes, the same message id twice
  ASSERT_TRUE(a.publishDurable("durable.dev-1", "first", {{"Rams-Holder", "instance-b"}}, "m-1"));
  ASSERT_TRUE(a.publishDurable("durable.dev-1", "first again", {}, "m-1"));
  ASSERT_TRUE(a.publishDurable("durable.dev-2", "second", {}, "m-2"));
  io_a.run_for(std::chrono::milliseconds(300));
  // THEN b gets both from the stream, in order, once each, with their headers
  ASSERT_TRUE(eventually([&] {
    io_b.run_for(std::chrono::milliseconds(20));
    return at_b.size() >= 2;
  }));
  io_b.run_for(std::chrono::milliseconds(300));
  ASSERT_EQ(at_b.size(), 2u);
  EXPECT_EQ(at_b[0].data, "first");
  EXPECT_EQ(at_b[0].origin, "instance-a");
  EXPECT_EQ(at_b[0].headers.at("Rams-Holder"), "instance-b");
  EXPECT_EQ(at_b[0].headers.count("Rams-Instance"), 0u);  // the origin is not a header of the message's own
  EXPECT_EQ(at_b[1].subject, "durable.dev-2");
  EXPECT_TRUE(at_a.empty());  // never its own
  EXPECT_EQ(a.stats().durable_published, 3u);
  EXPECT_EQ(a.stats().durable_failed, 1u);  // the one before setup
  a.close(std::chrono::milliseconds(1000));
  b.close(std::chrono::milliseconds(1000));
  EXPECT_FALSE(a.publishDurable("durable.dev-1", "after close", {}, "m-3"));
}

}  // namespace
}  // namespace rams::server::testing
