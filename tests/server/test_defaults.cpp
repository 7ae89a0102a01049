// Secure defaults and browser-facing details: anonymous viewing off unless asked for, /metrics behind a token,
// tokens in the query string only for /ws/live (downloads get signed links), Origin and Host checked, CSP,
// JSON-only writes, and the old silent clamps answered as validation errors.
#include <limits>
#include <thread>

#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

// The answer to a hand-made request on a fresh connection (status line and headers as text).
std::string rawHttp(uint16_t port, const std::string& request) {
  return rawExchange(port, request, 5000ms).received;
}

std::string upgradeRequest(uint16_t port, const std::string& target, const std::string& extra_headers) {
  return "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port) +
         "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
         "Sec-WebSocket-Version: 13\r\n" + extra_headers + "\r\n";
}

TEST(SecureDefaults, AnonymousViewingIsOffUnlessAskedFor) {
  EXPECT_FALSE(ServerConfig{}.anonymous_viewer);
  EXPECT_FALSE(parseServeArguments({}).anonymous_viewer);
  EXPECT_TRUE(parseServeArguments({"--allow-anonymous-view"}).anonymous_viewer);
  const auto with_more = parseServeArguments({"--allow-anonymous-view", "--port", "1234"});
  EXPECT_TRUE(with_more.anonymous_viewer);
  EXPECT_EQ(with_more.port, 1234);
  EXPECT_FALSE(parseServeArguments({"--allow-anonymous-view", "false"}).anonymous_viewer);
}

class DefaultServerTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override { config.anonymous_viewer = ServerConfig{}.anonymous_viewer; }
};

TEST_F(DefaultServerTest, ReadingNeedsATokenAndMetricsToo) {
  EXPECT_EQ(get(port_, "/api/v1/devices").status, 401u);
  EXPECT_FALSE(WsClient(port_, "/ws/live").connected());
  EXPECT_EQ(get(port_, "/metrics").status, 401u);
  EXPECT_EQ(get(port_, "/metrics", viewer_token_).status, 200u);
  EXPECT_EQ(get(port_, "/healthz").status, 200u);
}

class AnonymousViewTest : public ServerFixture {};  // the fixture allows anonymous viewing

TEST_F(AnonymousViewTest, MetricsNeedATokenEvenWhenAnonymousViewingIsOn) {
  EXPECT_EQ(get(port_, "/api/v1/devices").status, 200u);
  const auto metrics = get(port_, "/metrics");
  EXPECT_EQ(metrics.status, 401u);
  EXPECT_EQ(metrics.parsed()["code"], "unauthorized");
}

TEST_F(DefaultServerTest, AQueryStringTokenOpensOnlyTheLiveWebSocket) {
  EXPECT_EQ(get(port_, "/api/v1/devices?token=" + viewer_token_).status, 401u);
  EXPECT_EQ(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1?token=" + operator_token_, R"({"name":"x"})").status, 401u);
  WsClient live(port_, "/ws/live?token=" + viewer_token_);
  EXPECT_TRUE(live.connected());
}

TEST_F(DefaultServerTest, DownloadsUseSignedShortLivedLinks) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  const auto created = httpRequest(port_, "POST", "/api/v1/tests",
                                   R"({"name":"t","start_ns":)" + std::to_string(kT0 - 1) + R"(,"surfaces":["dev-1"]})", operator_token_);
  ASSERT_EQ(created.status, 201u) << created.body;
  const auto id = std::to_string(created.parsed()["id"].get<int64_t>());
  EXPECT_EQ(get(port_, "/api/v1/tests/" + id + "/export-link").status, 401u);
  const auto link = get(port_, "/api/v1/tests/" + id + "/export-link", viewer_token_);
  ASSERT_EQ(link.status, 200u) << link.body;
  const std::string url = "/" + link.parsed()["url"].get<std::string>();
  EXPECT_EQ(url.find("token="), std::string::npos) << url;
  const auto csv = get(port_, url);  // no Authorization header: the link alone
  EXPECT_EQ(csv.status, 200u) << csv.body;
  EXPECT_EQ(std::count(csv.body.begin(), csv.body.end(), '\n'), 11);
  std::string forged = url;
  forged.back() = forged.back() == '0' ? '1' : '0';
  EXPECT_EQ(get(port_, forged).status, 401u);
  std::string other_test = url;
  other_test.replace(other_test.find("/tests/" + id + "/"), 8 + id.size(), "/tests/999/");
  EXPECT_EQ(get(port_, other_test).status, 401u);
  const auto by = url.find("by=bob");
  ASSERT_NE(by, std::string::npos) << url;
  EXPECT_EQ(get(port_, std::string(url).replace(by, 6, "by=root")).status, 401u);
  EXPECT_EQ(get(port_, "/api/v1/devices" + url.substr(url.find('?'))).status, 401u);  // only for an export
}

// A zoomed span and the metadata sidecar go through the same signed links: the span is signed with them, so a
// link cannot be stretched to other rows, repeated keys or extra ones are refused, and bad spans are 400 up front.
TEST_F(DefaultServerTest, SignedLinksCarryTheSpanAndCoverTheSidecar) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10)));  // one sample per ms
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  const auto created = httpRequest(port_, "POST", "/api/v1/tests",
                                   R"({"name":"t","start_ns":)" + std::to_string(kT0 - 1) + R"(,"surfaces":["dev-1"]})", operator_token_);
  ASSERT_EQ(created.status, 201u) << created.body;
  const auto id = std::to_string(created.parsed()["id"].get<int64_t>());
  const std::string from = std::to_string(kT0 + 2'000'000), to = std::to_string(kT0 + 5'000'000);
  const auto link = get(port_, "/api/v1/tests/" + id + "/export-link?from_ns=" + from + "&to_ns=" + to, viewer_token_);
  ASSERT_EQ(link.status, 200u) << link.body;
  const std::string csv_url = "/" + link.parsed()["url"].get<std::string>();
  const std::string meta_url = "/" + link.parsed()["metadata_url"].get<std::string>();
  EXPECT_EQ(csv_url.find("token="), std::string::npos) << csv_url;
  EXPECT_EQ(meta_url.find("token="), std::string::npos) << meta_url;
  const auto csv = get(port_, csv_url);
  ASSERT_EQ(csv.status, 200u) << csv.body;
  EXPECT_EQ(std::count(csv.body.begin(), csv.body.end(), '\n'), 1 + 4);  // header and the samples at 2..5 ms
  const auto meta = get(port_, meta_url);
  ASSERT_EQ(meta.status, 200u) << meta.body;
  EXPECT_EQ(meta.parsed()["from_ns"], kT0 + 2'000'000);
  EXPECT_EQ(meta.parsed()["to_ns"], kT0 + 5'000'000);
  EXPECT_EQ(meta.parsed()["test"]["name"], "t");

  const auto at = csv_url.find("to_ns=" + to);
  ASSERT_NE(at, std::string::npos) << csv_url;
  EXPECT_EQ(get(port_, std::string(csv_url).replace(at, 6 + to.size(), "to_ns=" + std::to_string(kT0 + 9'000'000))).status, 401u);
  EXPECT_EQ(get(port_, std::string(csv_url).replace(at, 6 + to.size() + 1, "")).status, 401u);  // span dropped
  EXPECT_EQ(get(port_, csv_url + "&to_ns=" + std::to_string(kT0 + 9'000'000)).status, 401u);   // repeated key
  EXPECT_EQ(get(port_, csv_url + "&max_points=4").status, 401u);                              // unsigned key
  EXPECT_EQ(get(port_, std::string(meta_url).replace(meta_url.find("export.json"), 11, "export.csv")).status, 401u);

  const auto bad = get(port_, "/api/v1/tests/" + id + "/export-link?from_ns=soon", viewer_token_);
  EXPECT_EQ(bad.status, 400u);
  EXPECT_NE(bad.body.find("from_ns"), std::string::npos) << bad.body;
  const auto backwards = get(port_, "/api/v1/tests/" + id + "/export-link?from_ns=" + to + "&to_ns=" + from, viewer_token_);
  EXPECT_EQ(backwards.status, 400u);
  EXPECT_NE(backwards.body.find("to_ns"), std::string::npos) << backwards.body;
  EXPECT_EQ(get(port_, "/api/v1/tests/" + id + "/export-link?device=a%2Fb", viewer_token_).status, 400u);
}

TEST_F(DefaultServerTest, WritesNeedAJsonBody) {
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  const std::string body = R"({"name":"left aileron"})";
  const auto plain = rawHttp(port_, "PATCH /api/v1/devices/dev-1 HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " +
                                        operator_token_ + "\r\nContent-Type: text/plain\r\nContent-Length: " +
                                        std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body);
  EXPECT_EQ(plain.rfind("HTTP/1.1 415", 0), 0u) << plain;
  EXPECT_EQ(get(port_, "/api/v1/devices/dev-1", viewer_token_).parsed()["name"], "");
  EXPECT_EQ(httpRequest(port_, "PATCH", "/api/v1/devices/dev-1", body, operator_token_).status, 200u);  // JSON: fine
}

TEST_F(DefaultServerTest, LiveWebSocketChecksTheOrigin) {
  const auto foreign = rawHttp(port_, upgradeRequest(port_, "/ws/live?token=" + viewer_token_, "Origin: http://evil.example\r\n"));
  EXPECT_EQ(foreign.rfind("HTTP/1.1 403", 0), 0u) << foreign;
  EXPECT_NE(foreign.find("bad_origin"), std::string::npos) << foreign;
  const auto own = rawHttp(port_, upgradeRequest(port_, "/ws/live?token=" + viewer_token_,
                                                 "Origin: http://127.0.0.1:" + std::to_string(port_) + "\r\n"));
  EXPECT_EQ(own.rfind("HTTP/1.1 101", 0), 0u) << own;
}

TEST_F(DefaultServerTest, EveryAnswerCarriesTheBrowserSecurityHeaders) {
  for (const std::string target : {"/healthz", "/", "/api/v1/nothing"}) {
    const auto answer = rawHttp(port_, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
    EXPECT_NE(answer.find("Content-Security-Policy: default-src 'self'"), std::string::npos) << target << answer;
    EXPECT_NE(answer.find("frame-ancestors 'none'"), std::string::npos) << target;
    EXPECT_NE(answer.find("Referrer-Policy: no-referrer"), std::string::npos) << target;
  }
}

TEST_F(DefaultServerTest, BinaryFramesAndTheOldClampsAreValidationErrors) {
  WsClient live(port_, "/ws/live?token=" + viewer_token_);
  ASSERT_TRUE(live.connected());
  ASSERT_TRUE(live.write(R"({"v":1,"type":"subscribe","devices":["*"]})", true));  // binary: not a subscribe
  auto reply = live.readMessage(3000ms);
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).code, pj::ErrorCode::not_allowed);
  ASSERT_TRUE(live.write(R"({"v":1,"type":"subscribe","devices":["*"],"max_rate_hz":1e-10})"));
  reply = live.readMessage(3000ms);
  ASSERT_TRUE(reply && std::holds_alternative<pj::Error>(*reply));
  EXPECT_EQ(std::get<pj::Error>(*reply).field, "max_rate_hz");

  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-1", 1, kT0, 10)));
  ASSERT_TRUE(waitAck(*gateway, "dev-1", 1));
  std::string nested = "1";
  for (int i = 0; i < 20; ++i) nested = R"({"a":)" + nested + "}";
  const auto deep = httpRequest(port_, "POST", "/api/v1/devices/dev-1/commands/set_config", R"({"args":)" + nested + "}",
                                operator_token_);
  EXPECT_EQ(deep.status, 400u) << deep.body;
  EXPECT_NE(deep.body.find("args"), std::string::npos) << deep.body;
  EXPECT_EQ(get(port_, "/api/v1/commands", viewer_token_).parsed()["commands"].size(), 0u);  // nothing stored or sent

  const auto late = httpRequest(port_, "POST", "/api/v1/tests",
                                R"({"name":"t","start_ns":)" + std::to_string(std::numeric_limits<int64_t>::max()) + "}",
                                operator_token_);
  EXPECT_EQ(late.status, 400u) << late.body;
  EXPECT_NE(late.body.find("start_ns"), std::string::npos) << late.body;
}

class PublicBindTest : public ServerFixture {
 protected:
  void configure(ServerConfig& config) override {
    config.listen_address = "::";
    config.allowed_hosts = {"rams.hangar.lan"};
  }
};

TEST_F(PublicBindTest, OnANonLoopbackAddressTheHostMustNameThisServer) {
  auto status = [&](const std::string& host) {
    const auto answer = rawHttp(port_, "GET /healthz HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n");
    return answer.substr(0, 12);
  };
  EXPECT_EQ(status("attacker.example"), "HTTP/1.1 400");
  EXPECT_EQ(status("attacker.example:" + std::to_string(port_)), "HTTP/1.1 400");
  EXPECT_EQ(status("127.0.0.1:" + std::to_string(port_)), "HTTP/1.1 200");
  EXPECT_EQ(status("[::1]:" + std::to_string(port_)), "HTTP/1.1 200");
  EXPECT_EQ(status("localhost"), "HTTP/1.1 200");
  EXPECT_EQ(status("RAMS.hangar.lan:8080"), "HTTP/1.1 200");
}

}  // namespace
}  // namespace rams::server::testing
