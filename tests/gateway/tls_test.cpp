// A successful wss:// session with certificate verification on: a TLS WebSocket peer (Beast + OpenSSL) on
// 127.0.0.1 with a server certificate signed by a CA made for this test (openssl CLI, temp dir). The same
// gateway without the CA must refuse the peer.
#include <gtest/gtest.h>

#include <unistd.h>

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <cstdlib>
#include <nlohmann/json.hpp>

#include "fixtures.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host::test {
namespace {

using namespace std::chrono_literals;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace json = proto::json;
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);

// CA and a server certificate for IP 127.0.0.1 signed by it, with the openssl command-line tool.
bool makeCertificates(const std::filesystem::path& dir) {
  const std::string d = dir.string();
  const std::string script =
      "cd '" + d + "' && "
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout ca.key -out ca.pem"
      " -days 2 -subj /CN=rams-test-ca && "
      "openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -keyout server.key -out server.csr"
      " -subj /CN=127.0.0.1 && "
      "printf 'subjectAltName=IP:127.0.0.1\\n' > ext.cnf && "
      "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2"
      " -extfile ext.cnf";
  return std::system((script + " > openssl.log 2>&1").c_str()) == 0;
}

class TlsPeer {
 public:
  explicit TlsPeer(const std::filesystem::path& dir) : acceptor_(io_, {asio::ip::make_address("127.0.0.1"), 0}) {
    tls_.use_certificate_chain_file((dir / "server.pem").string());
    tls_.use_private_key_file((dir / "server.key").string(), asio::ssl::context::pem);
    asio::co_spawn(io_, accept(), asio::detached);
    thread_ = std::thread([this] { io_.run(); });
  }
  ~TlsPeer() {
    io_.stop();
    thread_.join();
  }
  unsigned short port() const { return acceptor_.local_endpoint().port(); }
  std::atomic<std::uint64_t> samples{0}, hellos{0}, failed_handshakes{0};

 private:
  asio::awaitable<void> accept() {
    for (;;) {
      auto [error, socket] = co_await acceptor_.async_accept(kNoThrow);
      if (error) co_return;
      asio::co_spawn(io_, serve(std::move(socket)), asio::detached);
    }
  }
  asio::awaitable<void> serve(asio::ip::tcp::socket socket) {
    beast::websocket::stream<asio::ssl::stream<asio::ip::tcp::socket>> ws(std::move(socket), tls_);
    auto [tls_error] = co_await ws.next_layer().async_handshake(asio::ssl::stream_base::server, kNoThrow);
    if (tls_error) {
      ++failed_handshakes;
      co_return;
    }
    auto [accept_error] = co_await ws.async_accept(kNoThrow);
    if (accept_error) co_return;
    ws.text(true);
    beast::flat_buffer buffer;
    for (;;) {
      auto [read_error, n] = co_await ws.async_read(buffer, kNoThrow);
      if (read_error) co_return;
      auto parsed = json::parseMessage(beast::buffers_to_string(buffer.data()));
      buffer.consume(buffer.size());
      const auto* message = std::get_if<json::Message>(&parsed);
      if (!message) continue;
      std::string answer;
      if (std::get_if<json::GatewayHello>(message)) {
        ++hellos;
        answer = json::serialize(json::Welcome{});
      } else if (const auto* batch = std::get_if<json::MeasurementBatch>(message)) {
        samples += batch->samples.size();
        answer = json::serialize(json::Ack{batch->device, batch->seq});
      }
      if (answer.empty()) continue;
      auto [write_error, written] = co_await ws.async_write(asio::buffer(answer), kNoThrow);
      if (write_error) co_return;
    }
  }

  asio::io_context io_;
  asio::ssl::context tls_{asio::ssl::context::tls_server};
  asio::ip::tcp::acceptor acceptor_;
  std::thread thread_;
};

TEST(GatewayTls, VerifiedWssSessionDeliversAndAnUnknownCaIsRefused) {
  const auto dir = std::filesystem::temp_directory_path() / ("rams-gateway-tls-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(makeCertificates(dir)) << "openssl failed; see " << (dir / "openssl.log");
  TlsPeer peer(dir);
  FakeDevice device(dir / "ttyRAMS0", "RAMS-TLS-0001");
  const std::string url = "wss://127.0.0.1:" + std::to_string(peer.port()) + "/ws/gateway";
  auto run = [&](const std::string& name, std::vector<std::string> extra) {
    const auto status_port = freePort();
    std::vector<std::string> args = {"--server", url, "--token", "secret", "--gateway_id", name,
                                     "--device", (dir / "ttyRAMS0").string(),
                                     "--outbox", (dir / (name + ".sqlite")).string(), "--outbox_sync", "normal",
                                     "--status_listen", "127.0.0.1:" + std::to_string(status_port),
                                     "--reconnect_min", "50", "--reconnect_max", "300"};
    args.insert(args.end(), extra.begin(), extra.end());
    return std::pair(std::make_unique<GatewayProcess>(args, dir / (name + ".log")), status_port);
  };
  {
    auto [gateway, status_port] = run("verified", {"--ca_file", (dir / "ca.pem").string()});
    ASSERT_TRUE(waitUntil([&] { return peer.hellos > 0; }, 10s)) << gateway->logText();
    std::this_thread::sleep_for(300ms);  // the device's hello names it first
    device.sendMeasurements(400);
    ASSERT_TRUE(waitUntil([&] { return peer.samples == 400; }, 10s)) << peer.samples << "\n" << gateway->logText();
    const auto status = nlohmann::json::parse(httpGet(status_port, "/status"), nullptr, false);
    EXPECT_EQ(status["uplink"]["state"], "connected") << status.dump();
    EXPECT_EQ(peer.failed_handshakes, 0u);
    EXPECT_EQ(gateway->terminate(), 0);
    device.releaseExclusive();
  }
  {
    auto [gateway, status_port] = run("unverified", {});  // system CA store: the test CA is not in it
    ASSERT_TRUE(waitUntil([&] { return peer.failed_handshakes >= 2; }, 10s)) << gateway->logText();
    const auto status = nlohmann::json::parse(httpGet(status_port, "/status"), nullptr, false);
    EXPECT_NE(status["uplink"]["state"], "connected") << status.dump();
    EXPECT_NE(gateway->logText().find("TLS handshake"), std::string::npos) << gateway->logText();
    EXPECT_EQ(peer.hellos, 1u);  // nothing went to the unverified peer
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace rams::host::test
