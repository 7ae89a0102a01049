// TLS in the process: HTTPS and wss:// next to plain HTTP/ws on the one port, --tls-required, hostile and
// stalled handshakes, certificate checks at start and the reload after a renewal. A CA and server certificates are made by the openssl
// command-line tool in a temporary directory for this run (no key is committed).
#include <csignal>
#include <cstdio>
#include <fstream>
#include <thread>

#include "child_process.hpp"
#include "server_fixture.hpp"

namespace rams::server::testing {
namespace {

using namespace std::chrono_literals;
constexpr int64_t kT0 = 1'765'000'000'000'000'000;

// Value of an unlabelled Prometheus metric, or -1 when absent.
double metricValue(const std::string& text, const std::string& name) {
  const std::string key = "\n" + name + " ";
  const auto at = text.find(key);
  if (at == std::string::npos) return -1;
  return std::stod(text.substr(at + key.size()));
}

// A certificate directory for the whole program (openssl takes a moment).
const std::filesystem::path& certificates() {
  static TempDir dir;
  static const bool made = makeTestCertificates(dir.path());
  EXPECT_TRUE(made) << "openssl failed: see " << (dir.path() / "openssl.log");
  return dir.path();
}

// A TLS client that trusts only `ca` (a file of certificates()).
TlsClient trusting(const std::string& ca, const std::string& host = "127.0.0.1") {
  return {(certificates() / ca).string(), host};
}

class TlsTest : public ServerFixture {
 protected:
  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(certificates() / "server.pem"));
    ServerFixture::SetUp();
  }
  void configure(ServerConfig& config) override {
    config.tls_cert_file = (certificates() / "server.pem").string();
    config.tls_key_file = (certificates() / "server.key").string();
    config.handshake_timeout_s = 2;
    config.tls_handshake_timeout_s = 1;
    tune(config);
  }
  virtual void tune(ServerConfig&) {}

  TlsClient tls(const std::string& host = "127.0.0.1") const { return trusting("ca.pem", host); }
  std::string metrics() { return httpsRequest(tls(), port_, "GET", "/metrics", "", viewer_token_).body; }

  // Reads until a live message for the device arrives (the live format belongs to the hub; only its type
  // prefix and the device name are relied on here).
  static bool receivesLive(WsClient& browser, const std::string& device) {
    const auto deadline = std::chrono::steady_clock::now() + 5s;
    while (std::chrono::steady_clock::now() < deadline) {
      auto text = browser.read(2000ms);
      if (!text) return false;
      if (text->find(R"("type":"live)") != std::string::npos && text->find(device) != std::string::npos) return true;
    }
    return false;
  }
};

TEST_F(TlsTest, HttpsAndPlainHttpAreServedOnTheSamePort) {
  auto https = httpsRequest(tls(), port_, "GET", "/api/v1/devices");
  EXPECT_EQ(https.status, 200u) << https.body;
  EXPECT_TRUE(https.parsed().is_object() || https.parsed().is_array()) << https.body;
  auto by_name = httpsRequest(tls("localhost"), port_, "GET", "/healthz");
  EXPECT_EQ(by_name.status, 200u);
  auto plain = get(port_, "/api/v1/devices");
  EXPECT_EQ(plain.status, 200u);
  EXPECT_EQ(plain.body, https.body);
  // A client that does not trust the server's issuer gets no answer.
  const TlsClient untrusting = trusting("expired.pem");
  EXPECT_EQ(httpsRequest(untrusting, port_, "GET", "/healthz").status, 0u);
  const auto text = metrics();
  EXPECT_GE(metricValue(text, "rams_tls_handshakes_total"), 3);  // two above, and this /metrics
  EXPECT_GE(metricValue(text, "rams_tls_handshake_failures_total"), 1);  // the untrusting client hung up
  EXPECT_EQ(metricValue(text, "rams_plain_refused_total"), 0);
}

TEST_F(TlsTest, WssGatewayIngestIsAckedAndWssAndPlainBrowsersGetLiveDataAtOnce) {
  WsClient tls_browser(port_, "/ws/live", tls());
  WsClient plain_browser(port_, "/ws/live");
  ASSERT_TRUE(tls_browser.connected());
  ASSERT_TRUE(plain_browser.connected());
  pj::Subscribe subscribe;
  subscribe.devices = {"dev-tls"};
  ASSERT_TRUE(tls_browser.send(subscribe));
  ASSERT_TRUE(plain_browser.send(subscribe));
  std::this_thread::sleep_for(200ms);

  WsClient gateway(port_, "/ws/gateway", tls());
  ASSERT_TRUE(gateway.connected());
  pj::GatewayHello hello;
  hello.gateway_id = "gw-tls";
  hello.token = gatewayToken("gw-tls");
  hello.software_version = "test-gateway";
  ASSERT_TRUE(gateway.send(hello));
  auto welcome = gateway.readMessage();
  ASSERT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome));
  for (uint64_t seq = 1; seq <= 5; ++seq) {
    ASSERT_TRUE(gateway.send(makeBatch("dev-tls", seq, kT0 + static_cast<int64_t>(seq) * 100'000'000, 100)));
  }
  EXPECT_TRUE(waitAck(gateway, "dev-tls", 5));
  EXPECT_EQ(storedRows("dev-tls"), 500);
  EXPECT_TRUE(receivesLive(tls_browser, "dev-tls"));
  EXPECT_TRUE(receivesLive(plain_browser, "dev-tls"));
  EXPECT_EQ(metricValue(metrics(), "rams_gateways_connected"), 1);
}

TEST_F(TlsTest, GarbageAfterAClientHelloStartIsDroppedAndTheServerKeepsServing) {
  // A TLS record and ClientHello header consistent enough to be detected as TLS (record of 64 bytes holding a
  // ClientHello of 60), then bytes that are no ClientHello.
  std::string hostile("\x16\x03\x01\x00\x40\x01\x00\x00\x3c", 9);
  hostile += std::string(60, '\x7f');
  const auto result = rawExchange(port_, hostile, 5000ms);
  ASSERT_TRUE(result.connected);
  EXPECT_TRUE(result.closed_by_server);
  EXPECT_EQ(result.received.find("HTTP/"), std::string::npos) << "answered as plain HTTP";
  EXPECT_LT(result.elapsed, 4000ms);
  EXPECT_EQ(httpsRequest(tls(), port_, "GET", "/healthz").status, 200u);
  EXPECT_GE(metricValue(metrics(), "rams_tls_handshake_failures_total"), 1);
}

TEST_F(TlsTest, StalledHandshakeAndSilentConnectionTimeOutAndFreeTheirSlots) {
  const double before = metricValue(metrics(), "rams_connections");  // counts the /metrics connection itself
  // The start of a ClientHello, then silence: the handshake deadline (1 s) closes it.
  const std::string stalled("\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03", 11);
  const auto handshake = rawExchange(port_, stalled, 8000ms);
  EXPECT_TRUE(handshake.closed_by_server);
  EXPECT_GE(handshake.elapsed, 900ms);
  EXPECT_LT(handshake.elapsed, 4000ms);
  // Nothing at all: the detection waits until the handshake deadline (2 s from accept).
  const auto silent = rawExchange(port_, "", 8000ms);
  EXPECT_TRUE(silent.closed_by_server);
  EXPECT_GE(silent.elapsed, 1900ms);
  EXPECT_LT(silent.elapsed, 6000ms);
  const auto text = metrics();
  EXPECT_EQ(metricValue(text, "rams_connections"), before);
  EXPECT_GE(metricValue(text, "rams_tls_handshake_failures_total"), 1);
}

// Loopback stands for a remote peer here (tests cannot connect from anywhere else).
// A renewal: the configured files are replaced by a pair from another CA and the server reloads them
// (rams-server does on SIGHUP). The test works on its own copies of the files.
class TlsReloadTest : public TlsTest {
 protected:
  void tune(ServerConfig& config) override {
    config.idle_timeout_s = 30;  // the browser below waits through the reloads without reading
    install("server.pem", "server.key");
    config.tls_cert_file = (files_.path() / "server.pem").string();
    config.tls_key_file = (files_.path() / "server.key").string();
  }
  void install(const std::string& cert, const std::string& key) const {
    std::filesystem::copy_file(certificates() / cert, files_.path() / "server.pem",
                               std::filesystem::copy_options::overwrite_existing);
    std::filesystem::copy_file(certificates() / key, files_.path() / "server.key",
                               std::filesystem::copy_options::overwrite_existing);
  }
  TempDir files_;
};

TEST_F(TlsReloadTest, NewConnectionsGetTheRenewedPairOpenOnesKeepTheirsAndABadPairIsRefused) {
  // GIVEN a server on the first CA's certificate, and a browser on wss:// with it
  ASSERT_EQ(httpsRequest(trusting("ca.pem"), port_, "GET", "/healthz").status, 200u);
  ASSERT_EQ(httpsRequest(trusting("ca2.pem"), port_, "GET", "/healthz").status, 0u);
  WsClient browser(port_, "/ws/live", trusting("ca.pem"));
  ASSERT_TRUE(browser.connected());
  pj::Subscribe subscribe;
  subscribe.devices = {"dev-renew"};
  ASSERT_TRUE(browser.send(subscribe));
  std::this_thread::sleep_for(200ms);

  // WHEN the renewed pair from the second CA is installed and reloaded
  install("server2.pem", "server2.key");
  EXPECT_EQ(server_->reloadTls(), "");

  // THEN new connections get it, and the open browser goes on receiving over its old session
  EXPECT_EQ(httpsRequest(trusting("ca2.pem"), port_, "GET", "/healthz").status, 200u);
  EXPECT_EQ(httpsRequest(trusting("ca.pem"), port_, "GET", "/healthz").status, 0u);
  auto gateway = connectGateway();
  ASSERT_TRUE(gateway->send(makeBatch("dev-renew", 1, kT0, 10)));
  EXPECT_TRUE(waitAck(*gateway, "dev-renew", 1));
  EXPECT_TRUE(receivesLive(browser, "dev-renew"));

  // WHEN an expired certificate, then a file that is no certificate, is installed: each reload is refused,
  // names what was wrong, and the renewed pair stays in use
  install("expired.pem", "server.key");
  EXPECT_NE(server_->reloadTls().find("expired"), std::string::npos);
  {
    std::ofstream garbage(files_.path() / "server.pem", std::ios::trunc);
    garbage << "not a certificate\n";
  }
  EXPECT_NE(server_->reloadTls().find("is not a PEM certificate"), std::string::npos);
  EXPECT_EQ(httpsRequest(trusting("ca2.pem"), port_, "GET", "/healthz").status, 200u);
  const auto text = get(port_, "/metrics", viewer_token_).body;
  EXPECT_EQ(metricValue(text, "rams_tls_reloads_total"), 1);
  EXPECT_EQ(metricValue(text, "rams_tls_reload_failures_total"), 2);
}

class TlsRequiredTest : public TlsTest {
  void tune(ServerConfig& config) override {
    config.tls_required = true;
    config.tls_plain_loopback_allowed = false;
  }
};

TEST_F(TlsRequiredTest, PlainConnectionsAreRefusedAndCounted) {
  EXPECT_EQ(get(port_, "/healthz").status, 0u);
  WsClient plain_gateway(port_, "/ws/gateway");
  EXPECT_FALSE(plain_gateway.connected());
  EXPECT_EQ(httpsRequest(tls(), port_, "GET", "/healthz").status, 200u);
  EXPECT_EQ(metricValue(metrics(), "rams_plain_refused_total"), 2);
}

// Dual-stack listener: the loopback client arrives as ::ffff:127.0.0.1 and is still loopback.
class TlsRequiredLoopbackTest : public TlsTest {
  void tune(ServerConfig& config) override {
    config.tls_required = true;
    config.listen_address = "::";
  }
};

TEST_F(TlsRequiredLoopbackTest, PlainConnectionsFromLoopbackAreServed) {
  EXPECT_EQ(get(port_, "/healthz").status, 200u);
  EXPECT_EQ(httpsRequest(tls(), port_, "GET", "/healthz").status, 200u);
  EXPECT_EQ(metricValue(metrics(), "rams_plain_refused_total"), 0);
}

class TlsStartTest : public ::testing::Test {
 protected:
  ServerConfig config(const std::string& cert, const std::string& key) {
    ServerConfig c;
    c.listen_address = "127.0.0.1";
    c.port = 0;
    c.data_dir = (dir_.path() / "data").string();
    c.web_root = dir_.path().string();
    c.log_level = "error";
    c.tls_cert_file = cert;
    c.tls_key_file = key;
    return c;
  }
  // The message of the std::invalid_argument the server start throws ("" when it starts).
  std::string startError(const ServerConfig& c) {
    try {
      Server server(c);
    } catch (const std::invalid_argument& error) {
      return error.what();
    }
    return "";
  }
  TempDir dir_;
};

TEST_F(TlsStartTest, BadCertificatesAndKeysStopTheStartNamingTheFile) {
  const auto d = certificates();
  const std::string cert = (d / "server.pem").string(), key = (d / "server.key").string();
  EXPECT_EQ(startError(config(cert, key)), "");
  const std::string missing = (dir_.path() / "missing.pem").string();
  EXPECT_NE(startError(config(missing, key)).find(missing), std::string::npos);
  EXPECT_NE(startError(config(cert, missing)).find(missing), std::string::npos);
  const std::string not_pem = (d / "ca.cnf").string();
  EXPECT_NE(startError(config(not_pem, key)).find(not_pem), std::string::npos);
  const auto mismatch = startError(config(cert, (d / "other.key").string()));
  EXPECT_NE(mismatch.find("other.key"), std::string::npos) << mismatch;
  EXPECT_NE(mismatch.find("not the private key"), std::string::npos) << mismatch;
  const auto expired = startError(config((d / "expired.pem").string(), key));
  EXPECT_NE(expired.find("expired"), std::string::npos) << expired;
  EXPECT_NE(expired.find("expired.pem"), std::string::npos) << expired;
  EXPECT_NE(startError(config(cert, "")).find("tls-key"), std::string::npos);
  auto required_without_tls = config("", "");
  required_without_tls.tls_required = true;
  EXPECT_NE(startError(required_without_tls).find("tls-required"), std::string::npos);
}

#ifdef RAMS_SERVER_BINARY
// The program's side of a renewal: SIGHUP reloads the files, SIGTERM still stops it cleanly.
TEST_F(TlsStartTest, RamsServerReloadsItsCertificateOnSighup) {
  const auto d = certificates();
  const auto cert = dir_.path() / "server.pem", key = dir_.path() / "server.key";
  std::filesystem::copy_file(d / "server.pem", cert);
  std::filesystem::copy_file(d / "server.key", key);
  test_support::ChildProcess server(RAMS_SERVER_BINARY,
                                    {"--listen", "127.0.0.1", "--port", "0", "--data-dir", (dir_.path() / "data").string(),
                                     "--tls-cert", cert.string(), "--tls-key", key.string()},
                                    dir_.path() / "server.log");
  uint16_t port = 0;
  for (int i = 0; i < 200 && port == 0; ++i) {
    const auto text = server.logText();
    const auto at = text.find("listening on 127.0.0.1:");
    if (at != std::string::npos && text.find('\n', at) != std::string::npos) {
      port = static_cast<uint16_t>(std::stoi(text.substr(at + 23)));
    } else {
      std::this_thread::sleep_for(100ms);
    }
  }
  ASSERT_NE(port, 0) << server.logText();
  EXPECT_EQ(httpsRequest(trusting("ca2.pem"), port, "GET", "/healthz").status, 0u);
  std::filesystem::copy_file(d / "server2.pem", cert, std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(d / "server2.key", key, std::filesystem::copy_options::overwrite_existing);
  ASSERT_TRUE(server.signal(SIGHUP));
  unsigned status = 0;
  for (int i = 0; i < 100 && status != 200u; ++i) {
    std::this_thread::sleep_for(100ms);
    status = httpsRequest(trusting("ca2.pem"), port, "GET", "/healthz").status;
  }
  EXPECT_EQ(status, 200u) << server.logText();
  EXPECT_NE(server.logText().find("\"tls_reloaded\""), std::string::npos);
  EXPECT_EQ(server.terminate(std::chrono::seconds(20)), 0) << server.logText();
}

TEST_F(TlsStartTest, RamsServerExitsNonZeroOnAMissingCertificate) {
  const std::string missing = (dir_.path() / "missing.pem").string();
  const std::string command = "timeout 20 " + std::string(RAMS_SERVER_BINARY) + " --listen 127.0.0.1 --port 0 --data-dir '" +
                              (dir_.path() / "data").string() + "' --tls-cert '" + missing + "' --tls-key '" +
                              (certificates() / "server.key").string() + "' 2>&1";
  FILE* pipe = popen(command.c_str(), "r");
  ASSERT_NE(pipe, nullptr);
  std::string output;
  char buffer[512];
  while (fgets(buffer, sizeof buffer, pipe)) output += buffer;
  const int status = pclose(pipe);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << output;
  EXPECT_NE(output.find(missing), std::string::npos) << output;
}
#endif

}  // namespace
}  // namespace rams::server::testing
