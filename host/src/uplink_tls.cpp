// wss:// sessions: certificate and host name verified unless --insecure (see uplink_session.hpp for why this is
// its own translation unit).
#include <boost/asio/ssl.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket/ssl.hpp>

#include "uplink_session.hpp"

namespace rams::host {

boost::asio::awaitable<void> Uplink::serveTls(const Endpoints& endpoints, const ServerAddress& address) {
  namespace asio = boost::asio;
  using namespace uplink_detail;
  asio::ssl::context tls(asio::ssl::context::tls_client);
  tls.set_options(asio::ssl::context::default_workarounds | asio::ssl::context::no_sslv2 |
                  asio::ssl::context::no_sslv3 | asio::ssl::context::no_tlsv1 | asio::ssl::context::no_tlsv1_1);
  boost::system::error_code tls_error;
  if (options_.insecure) {
    tls.set_verify_mode(asio::ssl::verify_none);
  } else {
    tls.set_verify_mode(asio::ssl::verify_peer);
    if (options_.ca_file.empty()) {
      tls.set_default_verify_paths(tls_error);
    } else {
      tls.load_verify_file(options_.ca_file, tls_error);
    }
    if (tls_error) {
      endSession("loading CA certificates " + options_.ca_file + ": " + tls_error.message());
      co_return;
    }
  }
  websocket::stream<beast::ssl_stream<beast::tcp_stream>> ws(io_, tls);
  if (!options_.insecure) ws.next_layer().set_verify_callback(asio::ssl::host_name_verification(address.host));
  if (!SSL_set_tlsext_host_name(ws.next_layer().native_handle(), address.host.c_str())) {
    endSession("TLS: cannot set SNI host name");
    co_return;
  }
  co_await connectAndServe(ws, endpoints, address, [&]() -> asio::awaitable<bool> {
    auto [error] = co_await ws.next_layer().async_handshake(asio::ssl::stream_base::client, kNoThrow);
    if (error) endSession("TLS handshake: " + error.message());
    co_return !error;
  });
}

}  // namespace rams::host
