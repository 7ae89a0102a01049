// The three kinds of connection on the one port: HTTP (REST, static files, CSV export), gateway ingest
// WebSocket and browser live WebSocket, each over plain TCP or TLS. Each runs on its own strand; at most one
// write is outstanding per stream.
#pragma once
#include <boost/asio.hpp>
#include <boost/beast.hpp>

#include <deque>
#include <memory>
#include <string>
#include <type_traits>

#include "admission.hpp"
#include "context.hpp"
#include "rams/proto/json/codec.hpp"

namespace boost::beast {
template <class NextLayer>
class ssl_stream;
}

namespace rams::server {

namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using Request = http::request<http::string_body>;

// Counts an open connection for as long as it lives (the total metric) and holds its place in one admission
// class (admission.hpp), which the sessions move as the connection identifies itself.
// With TLS it also holds the certificate and key the connection was accepted with, through every session the
// connection passes (HTTP, then a WebSocket after the upgrade), so that a reload cannot free them under it.
class ConnectionSlot {
 public:
  // After Admission::admit(address) succeeded: the slot releases that pending place.
  ConnectionSlot(Metrics& metrics, Admission& admission, std::string address, std::chrono::seconds handshake_timeout)
      : metrics_(&metrics), admission_(&admission), address_(std::move(address)),
        handshake_deadline_(std::chrono::steady_clock::now() + handshake_timeout) {
    ++metrics_->connections;
  }
  ~ConnectionSlot() {
    if (!metrics_) return;
    --metrics_->connections;
    admission_->release(address_, kind_);
  }
  ConnectionSlot(ConnectionSlot&& other) noexcept
      : metrics_(other.metrics_), admission_(other.admission_), address_(std::move(other.address_)),
        kind_(other.kind_), handshake_deadline_(other.handshake_deadline_), tls_(std::move(other.tls_)) {
    other.metrics_ = nullptr;
  }
  ConnectionSlot(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(const ConnectionSlot&) = delete;
  ConnectionSlot& operator=(ConnectionSlot&&) = delete;

  // False: that budget (or the address's cap) is full; the refusal is logged and counted, the class unchanged.
  bool become(ConnectionClass kind) {
    if (!admission_->move(address_, kind_, kind)) return false;
    kind_ = kind;
    return true;
  }
  ConnectionClass kind() const { return kind_; }
  // While pending: everything up to identification (TLS handshake, first request, gateway_hello) ends by then.
  std::chrono::steady_clock::time_point handshakeDeadline() const { return handshake_deadline_; }
  const std::string& address() const { return address_; }

  void holdTls(std::shared_ptr<net::ssl::context> tls) { tls_ = std::move(tls); }
  net::ssl::context& tls() const { return *tls_; }

 private:
  Metrics* metrics_;
  Admission* admission_;
  std::string address_;
  ConnectionClass kind_ = ConnectionClass::pending;
  std::chrono::steady_clock::time_point handshake_deadline_;
  std::shared_ptr<net::ssl::context> tls_;
};

// The two streams every session is instantiated for (one implementation each, templated on the stream; the
// TLS instantiations live in *_tls.cpp, the only translation units that include OpenSSL). The hub and
// WebSocketPeer do not see the stream.
using PlainStream = beast::tcp_stream;
using TlsStream = beast::ssl_stream<beast::tcp_stream>;
template <class Stream>
inline constexpr bool kIsTls = !std::is_same_v<Stream, PlainStream>;

// A new TCP connection: with TLS configured, tells a TLS ClientHello from plain HTTP by the first bytes
// (connection.cpp), then runs the HTTP session on the matching stream.
void startConnection(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot);
// buffer: bytes already read from the connection (the TLS detection's).
template <class Stream>
void startHttpSession(Context& context, beast::tcp_stream stream, beast::flat_buffer buffer, ConnectionSlot slot);
template <class Stream>
void startGatewaySession(Context& context, Stream stream, Request request, ConnectionSlot slot);
template <class Stream>
void startLiveSession(Context& context, Stream stream, Request request, ConnectionSlot slot, std::string principal);

// A WebSocket session as the hub sees it: messages are posted to the session's strand.
class WebSocketPeer {
 public:
  virtual ~WebSocketPeer() = default;
  // droppable: live data that may be dropped (oldest first) when the peer is slow.
  virtual void send(std::shared_ptr<const std::string> text, bool droppable) = 0;
  virtual void closeGoingAway() = 0;
};

}  // namespace rams::server
