// The test clients as templates on the stream (plain TCP or TLS): one implementation, instantiated in
// server_fixture.cpp (plain) and tls_clients.cpp (TLS, the only test unit that includes OpenSSL).
#pragma once
#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <functional>

#include "server_fixture.hpp"

namespace rams::server::testing::clients {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;

http::request<http::string_body> makeRequest(const std::string& method, const std::string& target,
                                             const std::string& body, const std::string& token);

// Runs io until done or the deadline.
void runUntil(net::io_context& io, const bool& done, std::chrono::milliseconds timeout);

// Connects the lowest layer to 127.0.0.1:port, then calls handshake (the TLS one, or nothing), then done(error).
template <class Stream>
void asyncConnect(Stream& stream, uint16_t port, std::function<void(beast::error_code)> done,
                  std::function<void(std::function<void(beast::error_code)>)> handshake) {
  beast::get_lowest_layer(stream).async_connect(
      net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port),
      [done = std::move(done), handshake = std::move(handshake)](beast::error_code error) mutable {
        if (error || !handshake) {
          done(error);
          return;
        }
        handshake(std::move(done));
      });
}

template <class Stream>
HttpResult exchange(net::io_context& io, Stream& stream, uint16_t port, const http::request<http::string_body>& request,
                    std::chrono::seconds timeout, std::function<void(std::function<void(beast::error_code)>)> handshake) {
  beast::get_lowest_layer(stream).expires_after(timeout);
  HttpResult result;
  auto response = std::make_shared<http::response_parser<http::string_body>>();
  response->body_limit(512u << 20);
  beast::flat_buffer buffer;
  asyncConnect(
      stream, port,
      [&](beast::error_code error) {
        if (error) return;
        http::async_write(stream, request, [&](beast::error_code e, size_t) {
          if (e) return;
          http::async_read(stream, buffer, *response, [&](beast::error_code, size_t) {});
        });
      },
      std::move(handshake));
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

}  // namespace rams::server::testing::clients

namespace rams::server::testing {

// The WebSocket client's state apart from the stream, and the stream-dependent operations.
struct WsClient::Impl {
  virtual ~Impl() = default;
  clients::net::io_context io;
  clients::beast::flat_buffer buffer;
  clients::beast::error_code error, read_error;
  bool pending_read = false;
  bool read_done = false;

  void runUntil(bool& flag, std::chrono::milliseconds timeout) { clients::runUntil(io, flag, timeout); }
  // binary: a binary frame instead of a text one.
  virtual void asyncWrite(const std::string& text, std::function<void(clients::beast::error_code)> done, bool binary) = 0;
  virtual void asyncRead(std::function<void(clients::beast::error_code)> done) = 0;
  virtual unsigned closeCode() const = 0;
  virtual std::string closeReason() const = 0;
};

template <class Stream>
struct WsImpl : WsClient::Impl {
  template <class... Args>
  explicit WsImpl(Args&&... args) : ws(io, std::forward<Args>(args)...) {}

  // handshake: the TLS handshake between TCP connect and the WebSocket upgrade, or empty.
  void connect(uint16_t port, const std::string& host, const std::string& target,
               std::function<void(std::function<void(clients::beast::error_code)>)> handshake) {
    clients::beast::get_lowest_layer(ws).expires_after(std::chrono::seconds(10));
    bool done = false;
    clients::asyncConnect(
        ws.next_layer(), port,
        [&](clients::beast::error_code e) {
          if (e) {
            error = e;
            done = true;
            return;
          }
          ws.async_handshake(host, target, [&](clients::beast::error_code h) {
            error = h;
            done = true;
          });
        },
        std::move(handshake));
    runUntil(done, std::chrono::seconds(10));
    if (!done) error = clients::net::error::timed_out;
    clients::beast::get_lowest_layer(ws).expires_never();
    ws.text(true);
  }

  void asyncWrite(const std::string& text, std::function<void(clients::beast::error_code)> done, bool binary) override {
    ws.binary(binary);
    ws.async_write(clients::net::buffer(text), [done = std::move(done)](clients::beast::error_code e, size_t) { done(e); });
  }
  void asyncRead(std::function<void(clients::beast::error_code)> done) override {
    ws.async_read(buffer, [done = std::move(done)](clients::beast::error_code e, size_t) { done(e); });
  }
  unsigned closeCode() const override { return ws.reason().code; }
  std::string closeReason() const override { return std::string(ws.reason().reason.data(), ws.reason().reason.size()); }

  clients::websocket::stream<Stream> ws;
};

}  // namespace rams::server::testing
