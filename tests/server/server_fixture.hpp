// A real rams-server in-process on 127.0.0.1:<free port> with a temporary data directory, plus small Beast
// clients (HTTP, WebSocket) whose every wait has a deadline.
#pragma once
#include <gtest/gtest.h>

#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <chrono>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <string>

#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/server.hpp"
#include "rams/server/store.hpp"

namespace rams::server::testing {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace pj = rams::proto::json;
using nlohmann::json;

class TempDir {
 public:
  TempDir() {
    std::random_device random;
    path_ = std::filesystem::temp_directory_path() / ("rams-server-test-" + std::to_string(random()) + std::to_string(random()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

struct HttpResult {
  unsigned status = 0;
  std::string body;
  std::string content_type;
  bool chunked = false;
  json parsed() const { return json::parse(body, nullptr, false); }
};

inline HttpResult httpRequest(uint16_t port, http::verb method, const std::string& target, const std::string& body = "",
                              const std::string& token = "", std::chrono::seconds timeout = std::chrono::seconds(20)) {
  net::io_context io;
  beast::tcp_stream stream(io);
  stream.expires_after(timeout);
  HttpResult result;
  http::request<http::string_body> request{method, target, 11};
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
    result.chunked = response->get().chunked();
  }
  return result;
}

inline HttpResult get(uint16_t port, const std::string& target, const std::string& token = "") {
  return httpRequest(port, http::verb::get, target, "", token);
}

// Synchronous-looking WebSocket client; read() gives up after a deadline.
class WsClient {
 public:
  WsClient(uint16_t port, const std::string& target) : ws_(io_) {
    beast::get_lowest_layer(ws_).expires_after(std::chrono::seconds(10));
    bool done = false;
    beast::get_lowest_layer(ws_).async_connect(
        net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port), [&](beast::error_code error) {
          if (error) {
            error_ = error;
            done = true;
            return;
          }
          ws_.async_handshake("127.0.0.1", target, [&](beast::error_code e) {
            error_ = e;
            done = true;
          });
        });
    runUntil(done, std::chrono::seconds(10));
    beast::get_lowest_layer(ws_).expires_never();
    ws_.text(true);
  }
  bool connected() const { return !error_; }
  beast::error_code error() const { return error_; }

  bool write(const std::string& text) {
    bool done = false;
    beast::error_code result;
    ws_.async_write(net::buffer(text), [&](beast::error_code error, size_t) {
      result = error;
      done = true;
    });
    runUntil(done, std::chrono::seconds(10));
    return done && !result;
  }
  template <class T>
  bool send(const T& message) {
    return write(pj::serialize(message));
  }

  // Next text message, or nullopt on close/error/deadline (after a deadline the client is unusable).
  std::optional<std::string> read(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
    if (!pending_read_) {
      pending_read_ = true;
      read_done_ = false;
      buffer_.clear();
      ws_.async_read(buffer_, [this](beast::error_code error, size_t) {
        read_error_ = error;
        read_done_ = true;
      });
    }
    runUntil(read_done_, timeout);
    if (!read_done_) return std::nullopt;
    pending_read_ = false;
    if (read_error_) {
      error_ = read_error_;
      return std::nullopt;
    }
    return beast::buffers_to_string(buffer_.data());
  }
  // Next message parsed by the protocol library (nullopt when nothing valid arrived).
  std::optional<pj::Message> readMessage(std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
    auto text = read(timeout);
    if (!text) return std::nullopt;
    auto parsed = pj::parseMessage(*text);
    if (auto* message = std::get_if<pj::Message>(&parsed)) return *message;
    return std::nullopt;
  }
  websocket::close_reason closeReason() const { return ws_.reason(); }

 private:
  void runUntil(bool& flag, std::chrono::milliseconds timeout) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    io_.restart();
    while (!flag && std::chrono::steady_clock::now() < deadline) {
      io_.run_one_for(std::chrono::milliseconds(20));
      if (io_.stopped()) io_.restart();
    }
  }

  net::io_context io_;
  websocket::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  beast::error_code error_, read_error_;
  bool pending_read_ = false;
  bool read_done_ = false;
};

// Server with a gateway token, an operator token, an admin token and a viewer token.
class ServerFixture : public ::testing::Test {
 protected:
  void SetUp() override { startServer(); }
  void TearDown() override { server_.reset(); }

  ServerConfig makeConfig() {
    ServerConfig config;
    config.listen_address = "127.0.0.1";
    config.port = 0;
    config.data_dir = (dir_.path() / "data").string();
    config.web_root = (dir_.path() / "web").string();
    config.log_level = "warn";
    configure(config);
    return config;
  }
  virtual void configure(ServerConfig&) {}

  void startServer() {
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

  void restartServer() {
    server_.reset();
    startServer();
  }

  // A connected, welcomed gateway.
  std::unique_ptr<WsClient> connectGateway(const std::string& id = "gw-1") {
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

  static pj::MeasurementBatch makeBatch(const std::string& device, uint64_t seq, int64_t t0_ns, size_t count,
                                        int64_t step_ns = 1'000'000) {
    pj::MeasurementBatch batch;
    batch.device = device;
    batch.seq = seq;
    for (size_t i = 0; i < count; ++i) {
      const int64_t t = t0_ns + static_cast<int64_t>(i) * step_ns;
      batch.samples.push(t, std::sin(static_cast<double>(t) * 1e-9), 1e-4, i % 2 == 0, 1e-5, 0);
    }
    return batch;
  }

  // Reads until an ack for the device with at least seq arrives.
  static bool waitAck(WsClient& client, const std::string& device, uint64_t seq,
                      std::chrono::milliseconds timeout = std::chrono::milliseconds(10000)) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < deadline) {
      auto message = client.readMessage(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()));
      if (!message) return false;
      if (auto* ack = std::get_if<pj::Ack>(&*message); ack && ack->device == device && ack->seq >= seq) return true;
    }
    return false;
  }

  int64_t storedRows(const std::string& device) {
    auto result = get(port_, "/api/v1/devices/" + device + "/measurements?from_ns=0&to_ns=4000000000000000000&max_points=1000000");
    if (result.status != 200) return -1;
    return result.parsed()["series"][0]["count"].get<int64_t>();
  }

  TempDir dir_;
  std::unique_ptr<Server> server_;
  uint16_t port_ = 0;
  std::string gateway_token_, operator_token_, admin_token_, viewer_token_;
};

}  // namespace rams::server::testing
