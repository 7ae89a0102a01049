// A new connection: with TLS configured, its first bytes tell a TLS ClientHello from plain HTTP
// (beast::async_detect_ssl, within the handshake deadline counted from accept); tls_required refuses plain peers that are not
// loopback. Without TLS the HTTP session starts at once.
#include "rams/server/log.hpp"
#include "sessions.hpp"
#include "tls.hpp"

namespace rams::server {

namespace {

class Detector : public std::enable_shared_from_this<Detector> {
 public:
  Detector(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot)
      : context_(context), stream_(std::move(socket)), slot_(std::move(slot)) {}

  void run() {
    stream_.expires_at(slot_.handshakeDeadline());
    beast::async_detect_ssl(stream_, buffer_, [self = shared_from_this()](beast::error_code error, bool tls) {
      self->onDetected(error, tls);
    });
  }

 private:
  void onDetected(beast::error_code error, bool tls) {
    if (error) return;  // closed or silent before sending anything: nothing to serve
    if (tls) {
      slot_.holdTls(context_.tls.current());
      startHttpSession<TlsStream>(context_, std::move(stream_), std::move(buffer_), std::move(slot_));
      return;
    }
    beast::error_code ignored;
    const auto peer = stream_.socket().remote_endpoint(ignored);
    if (!plainConnectionAllowed(context_.config, peer.address())) {
      ++context_.metrics.plain_refused;
      log(LogLevel::warn, "plain_refused",
          {{"peer", peer.address().to_string() + ":" + std::to_string(peer.port())}, {"tls", false},
           {"reason", "--tls-required: plain connections only from loopback"}});
      stream_.socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
      return;
    }
    startHttpSession<PlainStream>(context_, std::move(stream_), std::move(buffer_), std::move(slot_));
  }

  Context& context_;
  beast::tcp_stream stream_;
  ConnectionSlot slot_;
  beast::flat_buffer buffer_;
};

}  // namespace

void startConnection(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot) {
  if (!context.tls.enabled()) {
    startHttpSession<PlainStream>(context, beast::tcp_stream(std::move(socket)), {}, std::move(slot));
    return;
  }
  std::make_shared<Detector>(context, std::move(socket), std::move(slot))->run();
}

}  // namespace rams::server
