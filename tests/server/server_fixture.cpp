// The Beast side of server_fixture.hpp, compiled once.
#include "server_fixture.hpp"

#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <cmath>
#include <fstream>
#include <random>

#include "rams/server/log.hpp"
#include "rams/server/store.hpp"

namespace rams::server::testing {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

TempDir::TempDir() {
  std::random_device random;
  path_ = std::filesystem::temp_directory_path() / ("rams-server-test-" + std::to_string(random()) + std::to_string(random()));
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  std::error_code ignored;
  std::filesystem::remove_all(path_, ignored);
}

HttpResult httpRequest(uint16_t port, const std::string& method, const std::string& target, const std::string& body,
                       const std::string& token, std::chrono::seconds timeout) {
  net::io_context io;
  beast::tcp_stream stream(io);
  stream.expires_after(timeout);
  HttpResult result;
  http::request<http::string_body> request;
  request.method_string(method);
  request.target(target);
  request.version(11);
  request.set(http::field::host, "127.0.0.1");
  if (!token.empty()) request.set(http::field::authorization, "Bearer " + token);
  if (!body.empty()) {
    request.set(http::field::content_type, "application/json");
    request.body() = body;
  }
  request.prepare_payload();
  auto response = std::make_shared<http::response_parser<http::string_body>>();
  response->body_limit(512u << 20);
  beast::flat_buffer buffer;
  stream.async_connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port), [&](beast::error_code error) {
    if (error) return;
    http::async_write(stream, request, [&](beast::error_code e, size_t) {
      if (e) return;
      http::async_read(stream, buffer, *response, [&](beast::error_code, size_t) {});
    });
  });
  io.run();
  if (response->is_done()) {
    result.status = response->get().result_int();
    result.body = response->get().body();
    result.content_type = std::string(response->get()[http::field::content_type]);
    result.cache_control = std::string(response->get()[http::field::cache_control]);
    result.chunked = response->get().chunked();
  }
  return result;
}

HttpResult get(uint16_t port, const std::string& target, const std::string& token) {
  return httpRequest(port, "GET", target, "", token);
}

struct WsClient::Impl {
  net::io_context io;
  websocket::stream<beast::tcp_stream> ws{io};
  beast::flat_buffer buffer;
  beast::error_code error, read_error;
  bool pending_read = false;
  bool read_done = false;

  void runUntil(bool& flag, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    io.restart();
    while (!flag && std::chrono::steady_clock::now() < deadline) {
      io.run_one_for(std::chrono::milliseconds(20));
      if (io.stopped()) io.restart();
    }
  }
};

WsClient::WsClient(uint16_t port, const std::string& target) : impl_(std::make_unique<Impl>()) {
  auto& ws = impl_->ws;
  beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(10));
  bool done = false;
  beast::get_lowest_layer(ws).async_connect(
      net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port), [&](beast::error_code error) {
        if (error) {
          impl_->error = error;
          done = true;
          return;
        }
        ws.async_handshake("127.0.0.1", target, [&](beast::error_code e) {
          impl_->error = e;
          done = true;
        });
      });
  impl_->runUntil(done, std::chrono::seconds(10));
  if (!done) impl_->error = net::error::timed_out;
  beast::get_lowest_layer(ws).expires_never();
  ws.text(true);
}

WsClient::~WsClient() = default;

bool WsClient::connected() const { return !impl_->error; }

bool WsClient::write(const std::string& text) {
  bool done = false;
  beast::error_code result;
  impl_->ws.async_write(net::buffer(text), [&](beast::error_code error, size_t) {
    result = error;
    done = true;
  });
  impl_->runUntil(done, std::chrono::seconds(10));
  return done && !result;
}

std::optional<std::string> WsClient::read(std::chrono::milliseconds timeout) {
  auto& impl = *impl_;
  if (!impl.pending_read) {
    impl.pending_read = true;
    impl.read_done = false;
    impl.buffer.clear();
    impl.ws.async_read(impl.buffer, [&impl](beast::error_code error, size_t) {
      impl.read_error = error;
      impl.read_done = true;
    });
  }
  impl.runUntil(impl.read_done, timeout);
  if (!impl.read_done) return std::nullopt;
  impl.pending_read = false;
  if (impl.read_error) {
    impl.error = impl.read_error;
    return std::nullopt;
  }
  return beast::buffers_to_string(impl.buffer.data());
}

std::optional<pj::Message> WsClient::readMessage(std::chrono::milliseconds timeout) {
  auto text = read(timeout);
  if (!text) return std::nullopt;
  auto parsed = pj::parseMessage(*text);
  if (auto* message = std::get_if<pj::Message>(&parsed)) return *message;
  return std::nullopt;
}

unsigned WsClient::closeCode() const { return impl_->ws.reason().code; }

long residentKib() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return 0;
}

ServerConfig ServerFixture::makeConfig() {
  ServerConfig config;
  config.listen_address = "127.0.0.1";
  config.port = 0;
  config.data_dir = (dir_.path() / "data").string();
  config.web_root = (dir_.path() / "web").string();
  config.log_level = "warn";
  configure(config);
  return config;
}

void ServerFixture::startServer() {
  std::filesystem::create_directories(dir_.path() / "data");
  std::filesystem::create_directories(dir_.path() / "web");
  const ServerConfig config = makeConfig();
  if (gateway_token_.empty()) {
    Database db(config.databasePath(), Database::Mode::read_write);
    configureConnection(db, true);
    migrate(db);
    auto add = [&](Role role, const std::string& name) {
      const std::string token = newToken();
      store::addToken(db, name, role, hashToken(token), nowNs());
      return token;
    };
    gateway_token_ = add(Role::gateway, "gw-token");
    operator_token_ = add(Role::operator_, "alice");
    admin_token_ = add(Role::admin, "root");
    viewer_token_ = add(Role::viewer, "bob");
  }
  server_ = std::make_unique<Server>(config);
  server_->start();
  port_ = server_->port();
}

void ServerFixture::restartServer() {
  server_.reset();
  startServer();
}

std::unique_ptr<WsClient> ServerFixture::connectGateway(const std::string& id) {
  auto client = std::make_unique<WsClient>(port_, "/ws/gateway");
  EXPECT_TRUE(client->connected());
  pj::GatewayHello hello;
  hello.gateway_id = id;
  hello.token = gateway_token_;
  hello.software_version = "test-gateway";
  EXPECT_TRUE(client->send(hello));
  auto welcome = client->readMessage();
  EXPECT_TRUE(welcome && std::holds_alternative<pj::Welcome>(*welcome));
  return client;
}

pj::MeasurementBatch ServerFixture::makeBatch(const std::string& device, uint64_t seq, int64_t t0_ns, size_t count,
                                              int64_t step_ns) {
  pj::MeasurementBatch batch;
  batch.device = device;
  batch.seq = seq;
  for (size_t i = 0; i < count; ++i) {
    const int64_t t = t0_ns + static_cast<int64_t>(i) * step_ns;
    batch.samples.push(t, std::sin(static_cast<double>(t) * 1e-9), 1e-4, i % 2 == 0, 1e-5, 0);
  }
  return batch;
}

bool ServerFixture::waitAck(WsClient& client, const std::string& device, uint64_t seq, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    auto message = client.readMessage(
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
    if (!message) return false;
    if (auto* ack = std::get_if<pj::Ack>(&*message); ack && ack->device == device && ack->seq >= seq) return true;
  }
  return false;
}

int64_t ServerFixture::storedRows(const std::string& device) {
  auto result = get(port_, "/api/v1/devices/" + device + "/measurements?from_ns=0&to_ns=4000000000000000000&max_points=1000000");
  if (result.status != 200) return -1;
  return result.parsed()["series"][0]["count"].get<int64_t>();
}

}  // namespace rams::server::testing
