// ws:// sessions (see uplink_session.hpp for why this is its own translation unit).
#include "uplink_session.hpp"

namespace rams::host {

boost::asio::awaitable<void> Uplink::servePlain(const Endpoints& endpoints, const ServerAddress& address) {
  uplink_detail::websocket::stream<uplink_detail::beast::tcp_stream> ws(io_);
  co_await connectAndServe(ws, endpoints, address, []() -> boost::asio::awaitable<bool> { co_return true; });
}

}  // namespace rams::host
