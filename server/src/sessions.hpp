// The three kinds of connection on the one port: plain HTTP (REST, static files, CSV export), gateway ingest
// WebSocket and browser live WebSocket. Each runs on its own strand; at most one write is outstanding per stream.
#pragma once
#include <boost/asio.hpp>
#include <boost/beast.hpp>

#include <deque>
#include <memory>
#include <string>

#include "context.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using Request = http::request<http::string_body>;

// Counts an open connection for as long as it lives (limit and metric).
class ConnectionSlot {
 public:
  explicit ConnectionSlot(Metrics& metrics) : metrics_(&metrics) { ++metrics_->connections; }
  ~ConnectionSlot() {
    if (metrics_) --metrics_->connections;
  }
  ConnectionSlot(ConnectionSlot&& other) noexcept : metrics_(other.metrics_) { other.metrics_ = nullptr; }
  ConnectionSlot(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(ConnectionSlot&&) = delete;

 private:
  Metrics* metrics_;
};

void startHttpSession(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot);
void startGatewaySession(Context& context, beast::tcp_stream stream, Request request, ConnectionSlot slot);
void startLiveSession(Context& context, beast::tcp_stream stream, Request request, ConnectionSlot slot,
                      std::string principal);

// A WebSocket session as the hub sees it: messages are posted to the session's strand.
class WebSocketPeer {
 public:
  virtual ~WebSocketPeer() = default;
  // droppable: live data that may be dropped (oldest first) when the peer is slow.
  virtual void send(std::shared_ptr<const std::string> text, bool droppable) = 0;
  virtual void closeGoingAway() = 0;
};

}  // namespace rams::server
