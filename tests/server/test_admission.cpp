// Admission control: idle sockets, slowloris and browsers over their budgets do not keep other clients, and
// above all gateways, out; subscriptions are capped per connection and in total. The attacker talks from ::1,
// the honest clients from 127.0.0.1 (the server listens on :: for both), so the per-address cap tells them apart.
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;

// Default budgets; only the bind address differs, for the two client addresses.
class AdmissionTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override { config.listen_address = "::"; }
};

TEST_F(AdmissionTest, IdleSocketsFromOneAddressDoNotKeepHealthzOrAGatewayOut) {
  // As many idle sockets as the old single limit (256) allowed: they used to hold every slot.
  std::vector<std::unique_ptr<RawSocket>> idle;
  for (int i = 0; i < 256; ++i) {
    idle.push_back(std::make_unique<RawSocket>(port_, RawSocket::kAttacker));
    ASSERT_TRUE(idle.back()->connected());
  }
  std::this_thread::sleep_for(300ms);  // every accept has been handled
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(httpRequest(port_, "GET", "/healthz", "", "", 3s).status, 200u);
  auto gateway = connectGateway("gw-honest");
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, 1'765'000'000'000'000'000, 10)));
  EXPECT_TRUE(waitAck(*gateway, "dev-1", 1, 5000ms));
  EXPECT_LT(std::chrono::steady_clock::now() - start, 5s);
  const auto metrics = get(port_, "/metrics", viewer_token_).body;
  const size_t cap = ServerConfig{}.max_connections_per_address;
  EXPECT_EQ(metricValue(metrics, "rams_connections_refused_per_address_total"), 256.0 - static_cast<double>(cap));
  EXPECT_EQ(metricValue(metrics, "rams_connections_gateway"), 1);
  // The sockets the cap let in are closed at the handshake deadline (default 5 s from accept), not after 60 s.
  size_t closed = 0;
  for (auto& socket : idle) closed += socket->waitClosed(closed == 0 ? 7000ms : 100ms).has_value();
  EXPECT_EQ(closed, idle.size());
}

TEST_F(AdmissionTest, SlowlorisCannotStretchTheRequestDeadline) {
  // One header byte every 200 ms: the request used to have the whole 60 s idle timeout.
  RawSocket slow(port_, RawSocket::kAttacker);
  ASSERT_TRUE(slow.connected());
  const std::string request = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Padding: " + std::string(200, 'a') + "\r\n\r\n";
  const auto start = std::chrono::steady_clock::now();
  bool closed = false;
  for (char byte : request) {
    if (!slow.send(std::string(1, byte)) || slow.closedByServer()) {
      closed = true;
      break;
    }
    std::this_thread::sleep_for(200ms);
  }
  const auto took = std::chrono::steady_clock::now() - start;
  EXPECT_TRUE(closed);
  EXPECT_GE(took, 4500ms);   // --handshake-timeout 5 s from accept ...
  EXPECT_LT(took, 7000ms);   // ... and not one second longer for the bytes that kept coming
}

class ShortHandshakeTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override { config.handshake_timeout_s = 2; }
};

TEST_F(ShortHandshakeTest, AKeptAliveConnectionMustSendItsNextRequestWholeWithinTheDeadline) {
  RawSocket client(port_);
  ASSERT_TRUE(client.connected());
  ASSERT_TRUE(client.send("GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"));
  std::this_thread::sleep_for(500ms);
  EXPECT_FALSE(client.closedByServer());  // answered and kept alive
  std::this_thread::sleep_for(2500ms);    // idle past the handshake deadline: keep-alive waits --idle-timeout
  EXPECT_FALSE(client.closedByServer());
  const auto start = std::chrono::steady_clock::now();
  bool closed = false;
  for (int i = 0; i < 50 && !closed; ++i) {  // then a trickled request: the 2 s count from its first byte
    closed = !client.send("G") || client.closedByServer();
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_TRUE(closed);
  EXPECT_GE(std::chrono::steady_clock::now() - start, 1800ms);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 3500ms);
}


TEST_F(AdmissionTest, RefusalsAreLoggedOncePerAddressPerMinute) {
  ::testing::internal::CaptureStderr();
  std::vector<std::unique_ptr<RawSocket>> idle;
  for (int i = 0; i < 60; ++i) idle.push_back(std::make_unique<RawSocket>(port_, RawSocket::kAttacker));
  std::this_thread::sleep_for(300ms);
  const std::string logged = ::testing::internal::GetCapturedStderr();
  size_t lines = 0;
  for (size_t at = logged.find("\"connection_refused\""); at != std::string::npos;
       at = logged.find("\"connection_refused\"", at + 1)) {
    ++lines;
  }
  EXPECT_EQ(lines, 1u) << logged;
  EXPECT_NE(logged.find("\"peer\":\"::1\""), std::string::npos) << logged;
  EXPECT_NE(logged.find("max-connections-per-address"), std::string::npos) << logged;
}

class SmallBudgetTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override {
    config.max_anonymous_connections = 3;
    config.max_operator_connections = 3;
    config.max_gateway_connections = 2;
  }
};

TEST_F(SmallBudgetTest, GatewaysGetInWhileBrowsersAreOverTheirBudgets) {
  std::vector<std::unique_ptr<WsClient>> browsers;
  for (int i = 0; i < 3; ++i) {
    browsers.push_back(std::make_unique<WsClient>(port_, "/ws/live"));
    ASSERT_TRUE(browsers.back()->connected());
    browsers.push_back(std::make_unique<WsClient>(port_, "/ws/live?token=" + viewer_token_));
    ASSERT_TRUE(browsers.back()->connected());
  }
  // Both browser budgets full: a fourth of each is refused with 503 ...
  EXPECT_FALSE(WsClient(port_, "/ws/live").connected());
  EXPECT_FALSE(WsClient(port_, "/ws/live?token=" + viewer_token_).connected());
  const auto busy = httpRequest(port_, "GET", "/api/v1/devices", "", viewer_token_, 5s);
  EXPECT_EQ(busy.status, 503u);
  EXPECT_EQ(busy.parsed()["code"], "busy");
  EXPECT_NE(busy.parsed()["message"].get<std::string>().find("--max-operator-connections 3"), std::string::npos) << busy.body;
  // ... and a gateway still gets in, and its data is stored.
  auto gateway = connectGateway("gw-a");
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, 1'765'000'000'000'000'000, 10)));
  EXPECT_TRUE(waitAck(*gateway, "dev-1", 1, 5000ms));
  browsers.pop_back();  // an operator place frees up
  std::this_thread::sleep_for(200ms);
  const auto metrics = httpRequest(port_, "GET", "/metrics", "", admin_token_, 5s).body;
  EXPECT_EQ(metricValue(metrics, "rams_connections_anonymous"), 3);
  EXPECT_EQ(metricValue(metrics, "rams_connections_anonymous_limit"), 3);
  EXPECT_EQ(metricValue(metrics, "rams_connections_gateway"), 1);
  EXPECT_GE(metricValue(metrics, "rams_connections_refused_anonymous_total"), 1);
  EXPECT_GE(metricValue(metrics, "rams_connections_refused_operator_total"), 2);
}

TEST_F(SmallBudgetTest, AGatewayOverItsBudgetIsToldSoAndTheBadTokenDoesNotTakeAnOperatorPlace) {
  auto first = connectGateway("gw-a");
  auto second = connectGateway("gw-b");
  WsClient third(port_, "/ws/gateway");
  ASSERT_TRUE(third.connected());
  pj::GatewayHello hello;
  hello.gateway_id = "gw-c";
  hello.token = gatewayToken("gw-c");
  hello.software_version = "test-gateway";
  ASSERT_TRUE(third.send(hello));
  auto refusal = third.readMessage();
  ASSERT_TRUE(refusal && std::holds_alternative<pj::Error>(*refusal));
  EXPECT_EQ(std::get<pj::Error>(*refusal).code, pj::ErrorCode::busy);
  EXPECT_NE(std::get<pj::Error>(*refusal).message.find("--max-gateway-connections 2"), std::string::npos);
  EXPECT_FALSE(third.read(3000ms));
  EXPECT_EQ(third.closeCode(), 1013u);  // try again later
  // A bad token gets its 401 and the server closes the connection, which would else keep the operator place
  // it was given on trust: four clients that hold on do not fill the operator budget of 3.
  std::vector<std::unique_ptr<RawSocket>> bad;
  for (int i = 0; i < 4; ++i) {
    bad.push_back(std::make_unique<RawSocket>(port_));
    ASSERT_TRUE(bad.back()->send("GET /api/v1/devices HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer rams_wrong\r\n\r\n"));
  }
  for (auto& socket : bad) EXPECT_TRUE(socket->waitClosed(3000ms));
  EXPECT_EQ(httpRequest(port_, "GET", "/api/v1/devices", "", viewer_token_, 5s).status, 200u);
}

class SubscriptionCapTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override {
    config.max_subscriptions = 100;
    config.max_subscribed_names = 150;
  }
};

pj::Subscribe names(const std::string& prefix, int count) {
  pj::Subscribe subscribe;
  for (int i = 0; i < count; ++i) subscribe.devices.push_back(prefix + std::to_string(i));
  return subscribe;
}

TEST_F(SubscriptionCapTest, SubscriptionsAreCappedPerConnectionAndInTotal) {
  auto a = std::make_unique<WsClient>(port_, "/ws/live?token=" + viewer_token_);
  WsClient b(port_, "/ws/live?token=" + viewer_token_);
  ASSERT_TRUE(a->connected() && b.connected());
  ASSERT_TRUE(a->send(names("a", 101)));
  auto refused = a->readMessage(3000ms);
  ASSERT_TRUE(refused && std::holds_alternative<pj::Error>(*refused));
  EXPECT_NE(std::get<pj::Error>(*refused).message.find("--max-subscriptions 100"), std::string::npos);
  ASSERT_TRUE(a->send(names("a", 100)));  // the same names again count once
  ASSERT_TRUE(a->send(names("a", 100)));
  // Each connection's messages are handled on its own strand: b's subscribe must come after a's took effect.
  const auto subscribed = [&] {
    return metricValue(httpRequest(port_, "GET", "/metrics", "", admin_token_, 5s).body, "rams_subscribed_names");
  };
  for (int i = 0; i < 100 && subscribed() != 100; ++i) std::this_thread::sleep_for(20ms);
  ASSERT_EQ(subscribed(), 100);
  ASSERT_TRUE(b.send(names("b", 60)));   // 160 > 150 in total
  refused = b.readMessage(3000ms);
  ASSERT_TRUE(refused && std::holds_alternative<pj::Error>(*refused));
  EXPECT_NE(std::get<pj::Error>(*refused).message.find("--max-subscribed-names 150"), std::string::npos);
  ASSERT_TRUE(b.send(names("b", 50)));
  std::this_thread::sleep_for(300ms);
  auto metrics = httpRequest(port_, "GET", "/metrics", "", admin_token_, 5s).body;
  EXPECT_EQ(metricValue(metrics, "rams_subscribed_names"), 150);
  EXPECT_EQ(metricValue(metrics, "rams_subscribe_refused_total"), 2);
  // The subscribed names go with their connection.
  a.reset();
  std::this_thread::sleep_for(500ms);
  metrics = httpRequest(port_, "GET", "/metrics", "", admin_token_, 5s).body;
  EXPECT_EQ(metricValue(metrics, "rams_subscribed_names"), 50);
  ASSERT_TRUE(b.send(names("b", 100)));
  std::this_thread::sleep_for(300ms);
  metrics = httpRequest(port_, "GET", "/metrics", "", admin_token_, 5s).body;
  EXPECT_EQ(metricValue(metrics, "rams_subscribed_names"), 100);
}

}  // namespace
}  // namespace rams::server::testing
