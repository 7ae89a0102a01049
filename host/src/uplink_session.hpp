#pragma once
// The part of Uplink that depends on the stream type (plain TCP or TLS): connect, handshakes, and the session
// loops. Included by uplink_plain.cpp and uplink_tls.cpp only, so each stream type is compiled in its own
// translation unit (the coroutine instantiations are what makes this code slow to compile).
#include <boost/asio/as_tuple.hpp>
#include <boost/asio/experimental/awaitable_operators.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include "rams/host/log.hpp"
#include "rams/host/uplink.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host {

namespace uplink_detail {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
inline constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);
inline constexpr const char* kLog = "uplink";

template <class Ws>
void closeLowest(Ws& ws) {
  boost::system::error_code ignored;
  beast::get_lowest_layer(ws).socket().close(ignored);
}
}  // namespace uplink_detail

template <class Ws, class SecureStep>
boost::asio::awaitable<void> Uplink::connectAndServe(Ws& ws, const Endpoints& endpoints, const ServerAddress& address,
                                                     SecureStep secure) {
  using namespace uplink_detail;
  const std::string host_header = address.host + ":" + address.port;
  auto& lowest = beast::get_lowest_layer(ws);
  lowest.expires_after(options_.connect_timeout);
  auto [connect_error, endpoint] = co_await lowest.async_connect(endpoints, kNoThrow);
  if (connect_error) {
    endSession("connect " + host_header + ": " + connect_error.message());
    co_return;
  }
  // Batches are small and sent every 20 ms: Nagle would hold each one for the server's delayed ACK.
  boost::system::error_code ignored;
  lowest.socket().set_option(boost::asio::ip::tcp::no_delay(true), ignored);
  lowest.expires_after(options_.handshake_timeout);
  if (!co_await secure()) co_return;  // TLS handshake, or nothing for ws://
  lowest.expires_after(options_.handshake_timeout);
  auto [handshake_error] = co_await ws.async_handshake(host_header, address.target, kNoThrow);
  if (handshake_error) {
    endSession("WebSocket handshake: " + handshake_error.message());
    co_return;
  }
  lowest.expires_never();
  co_await serve(ws);
}

template <class Ws>
boost::asio::awaitable<bool> Uplink::write(Ws& ws, const std::string& text) {
  using namespace uplink_detail;
  writing_ = true;
  write_started_ = std::chrono::steady_clock::now();
  auto [error, written] = co_await ws.async_write(asio::buffer(text), kNoThrow);
  writing_ = false;
  if (error) {
    endSession("write: " + error.message());
    closeLowest(ws);
    co_return false;
  }
  co_return true;
}

template <class Ws>
boost::asio::awaitable<void> Uplink::readLoop(Ws& ws) {
  using namespace uplink_detail;
  beast::flat_buffer buffer;
  while (!session_over_) {
    auto [error, n] = co_await ws.async_read(buffer, kNoThrow);
    if (error) {
      endSession(error == websocket::error::closed ? "server closed the connection" : "read: " + error.message());
      break;
    }
    if (ws.got_text()) handleMessage(beast::buffers_to_string(buffer.data()));
    buffer.consume(buffer.size());
  }
  closeLowest(ws);
}

template <class Ws>
boost::asio::awaitable<void> Uplink::writeLoop(Ws& ws) {
  using namespace uplink_detail;
  while (!session_over_) {
    if (!welcomed_) {
      wake_.expires_after(std::chrono::milliseconds(50));
      co_await wake_.async_wait(kNoThrow);
      continue;
    }
    if (stopped_ && control_.empty()) {
      writing_ = true;
      write_started_ = std::chrono::steady_clock::now();
      co_await ws.async_close(websocket::close_code::going_away, kNoThrow);
      writing_ = false;
      endSession("gateway stopping");
      break;
    }
    if (!control_.empty()) {
      const std::string text = std::move(control_.front().text);
      control_.pop_front();
      if (!co_await write(ws, text)) break;
      continue;
    }
    if (stopped_) continue;
    reportDrops();
    // Every stored event goes out before any batch is read for sending, so an event always precedes its fence.
    if (const auto events = outbox_.eventsAfter(last_event_sent_, 16); !events.empty()) {
      for (const auto& event : events) {
        if (!co_await write(ws, event.payload)) co_return;
        last_event_sent_ = event.id;
      }
      continue;
    }
    std::vector<OutboxBatch> sendable;  // read at once: nothing may be appended between the event check and this
    for (const auto& device : outbox_.devicesWithBacklog()) {
      auto& flight = flights_[device];
      const std::size_t free = options_.inflight_batches - std::min(options_.inflight_batches, flight.unacked.size());
      if (free == 0) continue;
      for (auto& batch : outbox_.batchesAfter(device, flight.sent_seq, std::min<std::size_t>(free, 16)))
        sendable.push_back(std::move(batch));
    }
    for (const auto& batch : sendable) {
      if (!co_await write(ws, batch.payload)) co_return;
      auto& flight = flights_[batch.device];
      flight.sent_seq = batch.seq;
      flight.unacked.emplace_back(batch.seq, std::chrono::steady_clock::now());
      ++batches_sent_;
    }
    if (sendable.empty() && !session_over_ && !stopped_ && control_.empty()) {
      wake_.expires_after(std::chrono::seconds(1));
      co_await wake_.async_wait(kNoThrow);
    }
  }
  closeLowest(ws);
}

template <class Ws>
boost::asio::awaitable<void> Uplink::watchdog(Ws& ws) {
  using namespace uplink_detail;
  asio::steady_timer tick(io_);
  while (!session_over_) {
    tick.expires_after(std::chrono::milliseconds(100));
    co_await tick.async_wait(kNoThrow);
    if (const auto expired = expiredDeadline()) endSession(*expired);
  }
  closeLowest(ws);
}

template <class Ws>
boost::asio::awaitable<void> Uplink::serve(Ws& ws) {
  using namespace uplink_detail;
  using namespace asio::experimental::awaitable_operators;
  websocket::stream_base::timeout timeouts{};
  timeouts.handshake_timeout = options_.handshake_timeout;
  timeouts.idle_timeout = options_.idle_timeout;
  timeouts.keep_alive_pings = true;
  ws.set_option(timeouts);
  ws.read_message_max(proto::json::Limits{}.max_message_bytes);
  ws.text(true);
  // Nothing but the hello goes out before the welcome (writeLoop waits; watchdog enforces the deadline).
  if (!co_await write(ws, startSession())) co_return;
  co_await (readLoop(ws) || writeLoop(ws) || watchdog(ws));
}

}  // namespace rams::host
