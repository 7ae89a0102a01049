#include "rams/gateway/uplink.hpp"

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/experimental/awaitable_operators.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/websocket.hpp>
#include <boost/beast/websocket/ssl.hpp>
#include <optional>

#include "rams/gateway/log.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::gateway {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
namespace json = proto::json;
using namespace asio::experimental::awaitable_operators;

namespace {
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);
constexpr const char* kLog = "uplink";

struct ParsedUrl {
  bool tls = false;
  std::string host;
  std::string port;
  std::string target;
};

std::optional<ParsedUrl> parseUrl(const std::string& url) {
  ParsedUrl parsed;
  std::string rest;
  if (url.rfind("ws://", 0) == 0) {
    rest = url.substr(5);
  } else if (url.rfind("wss://", 0) == 0) {
    parsed.tls = true;
    rest = url.substr(6);
  } else {
    return std::nullopt;
  }
  const auto slash = rest.find('/');
  std::string authority = rest.substr(0, slash);
  parsed.target = slash == std::string::npos ? "/" : rest.substr(slash);
  parsed.port = parsed.tls ? "443" : "80";
  if (!authority.empty() && authority.front() == '[') {  // [IPv6]:port
    const auto close = authority.find(']');
    if (close == std::string::npos) return std::nullopt;
    parsed.host = authority.substr(1, close - 1);
    if (close + 1 < authority.size() && authority[close + 1] == ':') parsed.port = authority.substr(close + 2);
  } else if (const auto colon = authority.rfind(':'); colon != std::string::npos) {
    parsed.host = authority.substr(0, colon);
    parsed.port = authority.substr(colon + 1);
  } else {
    parsed.host = authority;
  }
  if (parsed.host.empty() || parsed.port.empty()) return std::nullopt;
  return parsed;
}

template <class Ws>
void closeLowest(Ws& ws) {
  boost::system::error_code ignored;
  beast::get_lowest_layer(ws).socket().close(ignored);
}
}  // namespace

const char* name(UplinkState state) {
  switch (state) {
    case UplinkState::disconnected: return "disconnected";
    case UplinkState::connecting: return "connecting";
    case UplinkState::connected: return "connected";
  }
  return "?";
}

Uplink::Uplink(asio::io_context& io, UplinkOptions options, Outbox& outbox, UplinkHandler& handler)
    : io_(io),
      options_(std::move(options)),
      outbox_(outbox),
      handler_(handler),
      backoff_(options_.reconnect_min, options_.reconnect_max),
      wake_(io),
      retry_timer_(io) {}

std::uint64_t Uplink::lastAckSeq(const std::string& device) const {
  const auto found = last_ack_seq_.find(device);
  return found == last_ack_seq_.end() ? 0 : found->second;
}

void Uplink::sendControl(std::string text, bool durable_across_reconnect) {
  if (control_.size() >= options_.max_control_messages) {
    control_.pop_front();
    ++control_dropped_;
  }
  control_.push_back(Control{std::move(text), durable_across_reconnect});
  notify();
}

void Uplink::notify() { wake_.cancel(); }

void Uplink::stop() {
  stopped_ = true;
  retry_timer_.cancel();
  wake_.cancel();
}

void Uplink::endSession(const std::string& reason) {
  if (!session_over_) {
    session_over_ = true;
    session_reason_ = reason;
  }
  wake_.cancel();
}

void Uplink::acknowledge(const std::string& device, std::uint64_t seq) {
  const std::uint64_t deleted = outbox_.acknowledge(device, seq);
  auto& last = last_ack_seq_[device];
  last = std::max(last, seq);
  last_ack_utc_ns_ = utcNowNs();
  auto& flight = flights_[device];
  while (!flight.unacked.empty() && flight.unacked.front().first <= seq) flight.unacked.pop_front();
  if (deleted > 0) notify();
}

void Uplink::handleMessage(const std::string& text) {
  auto parsed = json::parseMessage(text);
  if (const auto* error = std::get_if<json::ParseError>(&parsed)) {
    logWarning(kLog, "ignoring bad message from server: " + error->message);
    return;
  }
  const auto& message = std::get<json::Message>(parsed);
  if (const auto* ack = std::get_if<json::Ack>(&message)) {
    const auto& flight = flights_[ack->device];
    if (ack->seq > flight.sent_seq) {
      logWarning(kLog, "server acknowledged " + ack->device + " seq " + std::to_string(ack->seq) +
                           " beyond the last sent (" + std::to_string(flight.sent_seq) + "); clamped");
    }
    const std::uint64_t seq = std::min(ack->seq, flight.sent_seq);
    if (seq > 0) acknowledge(ack->device, seq);
  } else if (const auto* command = std::get_if<json::Command>(&message)) {
    handler_.onCommand(*command);
  } else if (const auto* error = std::get_if<json::Error>(&message)) {
    logWarning(kLog, std::string("server error ") + json::name(error->code) + ": " + error->message +
                         (error->ref.empty() ? "" : " (ref " + error->ref + ")"));
    if (error->code == json::ErrorCode::unauthorized || error->code == json::ErrorCode::unsupported_version) {
      endSession(std::string("server refused the gateway: ") + json::name(error->code) + ": " + error->message);
    }
  } else if (const auto* welcome = std::get_if<json::Welcome>(&message)) {
    if (welcomed_) return;
    welcomed_ = true;
    for (const auto& committed : welcome->committed) {
      // Never trust a committed seq past what this gateway ever assigned: that would delete unsent rows.
      const std::uint64_t seq = std::min(committed.seq, outbox_.lastSeq(committed.device));
      if (seq > 0) acknowledge(committed.device, seq);
    }
    state_ = UplinkState::connected;
    ++connects_;
    backoff_.succeeded();
    logInfo(kLog, "connected to " + options_.url + " as " + options_.gateway_id + "; outbox holds " +
                      std::to_string(outbox_.storedMeasurements()) + " measurements in " +
                      std::to_string(outbox_.storedBatches()) + " batches");
    // Whatever was queued for the previous connection and is regenerated on connect goes away.
    std::erase_if(control_, [](const Control& control) { return !control.durable; });
    handler_.onUplinkConnected();
    notify();
  } else {
    logWarning(kLog, std::string("ignoring unexpected message type ") + json::typeName(message));
  }
}

template <class Ws>
asio::awaitable<bool> Uplink::write(Ws& ws, const std::string& text) {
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
asio::awaitable<void> Uplink::readLoop(Ws& ws) {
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
asio::awaitable<void> Uplink::writeLoop(Ws& ws) {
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
    bool wrote = false;
    if (!control_.empty()) {
      const std::string text = std::move(control_.front().text);
      control_.pop_front();
      if (!co_await write(ws, text)) break;
      continue;
    }
    if (stopped_) continue;
    for (const auto& event : outbox_.pendingEvents(16)) {
      if (!co_await write(ws, event.payload)) co_return;
      outbox_.removeEvent(event.id);
      wrote = true;
    }
    for (const auto& drop : outbox_.unreportedDrops()) {
      json::Event event;
      event.device = drop.device;
      event.kind = json::EventKind::measurements_dropped;
      event.code = "outbox_full";
      event.count = drop.measurements;
      event.message = std::to_string(drop.measurements) + " measurements in " + std::to_string(drop.batches) +
                      " batches dropped unsent because the gateway outbox was full";
      event.t_ns = utcNowNs();
      if (!co_await write(ws, json::serialize(event))) co_return;
      logWarning(kLog, "reported " + event.message + " (device " + drop.device + ")");
      outbox_.markDropsReported(drop);
      wrote = true;
    }
    for (const auto& device : outbox_.devicesWithBacklog()) {
      auto& flight = flights_[device];
      const std::size_t free = options_.inflight_batches - std::min(options_.inflight_batches, flight.unacked.size());
      if (free == 0) continue;
      for (auto& batch : outbox_.batchesAfter(device, flight.sent_seq, std::min<std::size_t>(free, 16))) {
        if (!co_await write(ws, batch.payload)) co_return;
        flight.sent_seq = batch.seq;
        flight.unacked.emplace_back(batch.seq, std::chrono::steady_clock::now());
        ++batches_sent_;
        wrote = true;
      }
    }
    if (!wrote && !session_over_ && !stopped_ && control_.empty()) {
      wake_.expires_after(std::chrono::seconds(1));
      co_await wake_.async_wait(kNoThrow);
    }
  }
  closeLowest(ws);
}

template <class Ws>
asio::awaitable<void> Uplink::watchdog(Ws& ws) {
  asio::steady_timer tick(io_);
  while (!session_over_) {
    tick.expires_after(std::chrono::milliseconds(100));
    co_await tick.async_wait(kNoThrow);
    const auto now = std::chrono::steady_clock::now();
    if (!welcomed_ && now > welcome_deadline_) {
      endSession("no welcome from the server within " + std::to_string(options_.handshake_timeout.count()) + " ms");
    } else if (writing_ && now - write_started_ > options_.write_timeout) {
      endSession("write timed out after " + std::to_string(options_.write_timeout.count()) + " ms");
    } else {
      for (const auto& [device, flight] : flights_) {
        if (!flight.unacked.empty() && now - flight.unacked.front().second > options_.ack_timeout) {
          endSession("no ack for " + device + " seq " + std::to_string(flight.unacked.front().first) + " within " +
                     std::to_string(options_.ack_timeout.count()) + " ms");
          break;
        }
      }
    }
  }
  closeLowest(ws);
}

template <class Ws>
asio::awaitable<void> Uplink::serve(Ws& ws) {
  websocket::stream_base::timeout timeouts{};
  timeouts.handshake_timeout = options_.handshake_timeout;
  timeouts.idle_timeout = options_.idle_timeout;
  timeouts.keep_alive_pings = true;
  ws.set_option(timeouts);
  ws.read_message_max(json::Limits{}.max_message_bytes);
  ws.text(true);

  json::GatewayHello hello;
  hello.gateway_id = options_.gateway_id;
  hello.token = options_.token;
  hello.software_version = options_.software_version;
  welcomed_ = false;
  welcome_deadline_ = std::chrono::steady_clock::now() + options_.handshake_timeout;
  flights_.clear();
  // Nothing but the hello goes out before the welcome (writeLoop waits; watchdog enforces the deadline).
  if (!co_await write(ws, json::serialize(hello))) co_return;
  co_await (readLoop(ws) || writeLoop(ws) || watchdog(ws));
}

asio::awaitable<void> Uplink::connectAndServe() {
  const auto url = parseUrl(options_.url);
  if (!url) {
    endSession("bad server URL '" + options_.url + "'");
    co_return;
  }
  asio::ip::tcp::resolver resolver(io_);
  auto [resolve_error, endpoints] = co_await resolver.async_resolve(url->host, url->port, kNoThrow);
  if (resolve_error) {
    endSession("resolve " + url->host + ": " + resolve_error.message());
    co_return;
  }
  const std::string host_header = url->host + ":" + url->port;
  if (!url->tls) {
    websocket::stream<beast::tcp_stream> ws(io_);
    beast::get_lowest_layer(ws).expires_after(options_.connect_timeout);
    auto [connect_error, endpoint] = co_await beast::get_lowest_layer(ws).async_connect(endpoints, kNoThrow);
    if (connect_error) {
      endSession("connect " + host_header + ": " + connect_error.message());
      co_return;
    }
    beast::get_lowest_layer(ws).expires_after(options_.handshake_timeout);
    auto [handshake_error] = co_await ws.async_handshake(host_header, url->target, kNoThrow);
    if (handshake_error) {
      endSession("WebSocket handshake: " + handshake_error.message());
      co_return;
    }
    beast::get_lowest_layer(ws).expires_never();
    co_await serve(ws);
    co_return;
  }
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
  if (!options_.insecure) ws.next_layer().set_verify_callback(asio::ssl::host_name_verification(url->host));
  if (!SSL_set_tlsext_host_name(ws.next_layer().native_handle(), url->host.c_str())) {
    endSession("TLS: cannot set SNI host name");
    co_return;
  }
  beast::get_lowest_layer(ws).expires_after(options_.connect_timeout);
  auto [connect_error, endpoint] = co_await beast::get_lowest_layer(ws).async_connect(endpoints, kNoThrow);
  if (connect_error) {
    endSession("connect " + host_header + ": " + connect_error.message());
    co_return;
  }
  beast::get_lowest_layer(ws).expires_after(options_.connect_timeout);
  auto [tls_handshake_error] = co_await ws.next_layer().async_handshake(asio::ssl::stream_base::client, kNoThrow);
  if (tls_handshake_error) {
    endSession("TLS handshake: " + tls_handshake_error.message());
    co_return;
  }
  beast::get_lowest_layer(ws).expires_after(options_.handshake_timeout);
  auto [handshake_error] = co_await ws.async_handshake(host_header, url->target, kNoThrow);
  if (handshake_error) {
    endSession("WebSocket handshake: " + handshake_error.message());
    co_return;
  }
  beast::get_lowest_layer(ws).expires_never();
  co_await serve(ws);
}

asio::awaitable<void> Uplink::run() {
  if (options_.url.rfind("wss://", 0) == 0 && options_.insecure) {
    logWarning(kLog, "--insecure: the server certificate is NOT verified; anyone on the path can read and inject data");
  }
  while (!stopped_) {
    session_over_ = false;
    session_reason_.clear();
    state_ = UplinkState::connecting;
    try {
      co_await connectAndServe();
    } catch (const std::exception& error) {  // e.g. the outbox failed; the link is dropped and retried
      endSession(std::string("internal error: ") + error.what());
    }
    const bool was_connected = state_ == UplinkState::connected;
    state_ = UplinkState::disconnected;
    last_error_ = session_reason_;
    if (was_connected) {
      std::erase_if(control_, [](const Control& control) { return !control.durable; });
      handler_.onUplinkDisconnected(session_reason_);
    }
    if (stopped_) break;
    const auto delay = backoff_.next();
    logWarning(kLog, (was_connected ? "disconnected: " : "connection failed: ") + session_reason_ + "; retry in " +
                         std::to_string(delay.count()) + " ms (attempt " + std::to_string(backoff_.attempts()) + ")");
    retry_timer_.expires_after(delay);
    co_await retry_timer_.async_wait(kNoThrow);
  }
  state_ = UplinkState::disconnected;
}

}  // namespace rams::gateway
