#include "rams/host/uplink.hpp"

#include <algorithm>
#include <stdexcept>

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/use_awaitable.hpp>

#include "rams/host/log.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host {

namespace asio = boost::asio;
namespace json = proto::json;

namespace {
constexpr auto kNoThrow = asio::as_tuple(asio::use_awaitable);
constexpr const char* kLog = "uplink";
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
      schedule_(options_.servers.size(), backoff_),
      wake_(io),
      retry_timer_(io) {
  if (options_.servers.empty()) throw std::invalid_argument("uplink: no server URL");
}

std::optional<ServerAddress> parseServerUrl(const std::string& url) {
  // No spaces, control characters, quotes or backslashes: the URL is also a label value in /metrics.
  const auto unfit = [](char c) { return static_cast<unsigned char>(c) <= ' ' || c == '"' || c == '\\' || c == 0x7f; };
  if (std::any_of(url.begin(), url.end(), unfit)) return std::nullopt;
  ServerAddress parsed;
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
  if (parsed.host.empty() || parsed.port.empty() || parsed.port.size() > 5) return std::nullopt;
  if (!std::all_of(parsed.port.begin(), parsed.port.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return std::nullopt;
  if (const auto port = std::stoul(parsed.port); port == 0 || port > 65535) return std::nullopt;
  return parsed;
}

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
  try {
    outbox_.acknowledge(device, seq);
  } catch (const std::exception& error) {
    // The rows stay (a later ack deletes them, a resend is a duplicate the server ignores); the upload goes on.
    logWarning(kLog, "outbox: acknowledged batches of " + device + " not deleted yet: " + error.what());
  }
  auto& last = last_ack_seq_[device];
  last = std::max(last, seq);
  last_ack_utc_ns_ = nowNs();
  auto& flight = flights_[device];
  while (!flight.unacked.empty() && flight.unacked.front().first <= seq) flight.unacked.pop_front();
  notify();  // the in-flight window has room again
}

void Uplink::resendLostAsEmpty(const std::string& device, std::uint64_t committed) {
  try {
    const std::uint64_t oldest = outbox_.oldestSeq(device).value_or(outbox_.lastSeq(device) + 1);
    if (committed + 1 >= oldest) return;
    // Without this the server would refuse the oldest stored batch as one after a gap, on every connection.
    const std::uint64_t first = committed + 1, last = oldest - 1;
    const bool one = first == last;
    const std::string range =
        one ? "batch " + std::to_string(first) : "batches " + std::to_string(first) + ".." + std::to_string(last);
    json::Event event;
    event.device = device;
    event.kind = json::EventKind::batches_lost;
    event.code = "not_in_server_database";
    event.count = last - first + 1;
    event.message = range + (one ? " was" : " were") + " acknowledged, but the server's database does not hold " +
                    (one ? "it" : "them") + " (restored from an older backup, or a replica promoted): sent again " +
                    "empty, " + (one ? "its" : "their") + " measurements are lost";
    event.t_ns = nowNs();
    outbox_.storeLostAsEmpty(device, first, last, json::serialize(event));
    logWarning(kLog, "server " + currentServer() + " holds " + device + " only up to seq " +
                         std::to_string(committed) + ", below what was acknowledged: " + range +
                         " lost, sent again empty so that the rest can be stored");
  } catch (const std::exception& error) {
    // The server refuses the next batch as one after a gap and the session ends; the next welcome tries again.
    logWarning(kLog, "outbox: batches of " + device + " the server lost not recorded yet: " + error.what());
  }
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
    if (storage_refused_) {
      storage_refused_ = false;
      backoff_.succeeded();
      welcomed_at_ = std::chrono::steady_clock::now();  // the session counts as healthy from now on
    }
  } else if (const auto* command = std::get_if<json::Command>(&message)) {
    handler_.onCommand(*command);
  } else if (const auto* error = std::get_if<json::Error>(&message)) {
    logWarning(kLog, std::string("server error ") + json::name(error->code) + ": " + error->message +
                         (error->ref.empty() ? "" : " (ref " + error->ref + ")"));
    if (error->code == json::ErrorCode::unauthorized || error->code == json::ErrorCode::unsupported_version) {
      endSession(std::string("server refused the gateway: ") + json::name(error->code) + ": " + error->message);
    } else if (error->field == "seq") {
      // A batch was not stored (the server's disk, or it followed one that was not): the server acknowledges
      // nothing past it, so everything after the last ack goes again, in order, on a new connection.
      storage_refused_ = true;
      endSession(std::string("server did not store a batch: ") + error->message);
    }
  } else if (const auto* welcome = std::get_if<json::Welcome>(&message)) {
    if (welcomed_) return;
    welcomed_ = true;
    for (const auto& committed : welcome->committed) {
      // Never trust a committed seq past what this gateway ever assigned: that would delete unsent rows.
      const std::uint64_t seq = std::min(committed.seq, outbox_.lastSeq(committed.device));
      if (seq > 0) acknowledge(committed.device, seq);
      resendLostAsEmpty(committed.device, seq);
    }
    state_ = UplinkState::connected;
    ++connects_;
    // A server that refused to store (its disk) does not make the session healthy until it acknowledges again:
    // otherwise servers that all refuse would be visited one after the other without any backoff.
    if (!storage_refused_) {
      backoff_.succeeded();
      welcomed_at_ = std::chrono::steady_clock::now();
    }
    logInfo(kLog, "connected to " + currentServer() + " as " + options_.gateway_id + "; outbox holds " +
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

std::string Uplink::startSession() {
  welcomed_ = false;
  welcomed_at_ = {};
  welcome_deadline_ = std::chrono::steady_clock::now() + options_.handshake_timeout;
  flights_.clear();
  last_event_sent_ = 0;
  json::GatewayHello hello;
  hello.gateway_id = options_.gateway_id;
  hello.token = options_.token;
  hello.software_version = options_.software_version;
  return json::serialize(hello);
}

std::optional<std::string> Uplink::expiredDeadline() const {
  const auto now = std::chrono::steady_clock::now();
  if (!welcomed_ && now > welcome_deadline_)
    return "no welcome from the server within " + std::to_string(options_.handshake_timeout.count()) + " ms";
  if (writing_ && now - write_started_ > options_.write_timeout)
    return "write timed out after " + std::to_string(options_.write_timeout.count()) + " ms";
  for (const auto& [device, flight] : flights_) {
    if (!flight.unacked.empty() && now - flight.unacked.front().second > options_.ack_timeout) {
      return "no ack for " + device + " seq " + std::to_string(flight.unacked.front().first) + " within " +
             std::to_string(options_.ack_timeout.count()) + " ms";
    }
  }
  return std::nullopt;
}

void Uplink::reportDrops() {
  std::vector<UnreportedDrop> reported;
  try {
    reported = outbox_.reportDrops([](const UnreportedDrop& drop) {
      json::Event event;
      event.device = drop.device;
      event.kind = json::EventKind::measurements_dropped;
      event.code = "outbox_full";
      event.count = drop.measurements;
      event.message = std::to_string(drop.measurements) + " measurements in " + std::to_string(drop.batches) +
                      " batches dropped unsent: the gateway outbox was full, or its disk";
      event.t_ns = nowNs();
      return json::serialize(event);
    });
  } catch (const std::exception& error) {
    // A full disk: the counts stay (in the outbox or in memory) and are reported once it can be written;
    // sending and acknowledging go on meanwhile.
    if (!drop_report_failed_) logWarning(kLog, std::string("outbox: drop report not written yet: ") + error.what());
    drop_report_failed_ = true;
    return;
  }
  drop_report_failed_ = false;
  for (const auto& drop : reported) {
    logWarning(kLog, "outbox full: " + std::to_string(drop.measurements) + " measurements of " + drop.device +
                         " dropped unsent; reporting it to the server");
  }
}

asio::awaitable<void> Uplink::resolveAndServe() {
  const std::string& url = currentServer();
  const auto address = parseServerUrl(url);
  if (!address) {
    endSession("bad server URL '" + url + "'");
    co_return;
  }
  asio::ip::tcp::resolver resolver(io_);
  auto [resolve_error, endpoints] = co_await resolver.async_resolve(address->host, address->port, kNoThrow);
  if (resolve_error) {
    endSession("resolve " + address->host + ": " + resolve_error.message());
    co_return;
  }
  if (address->tls) {
    co_await serveTls(endpoints, *address);
  } else {
    co_await servePlain(endpoints, *address);
  }
}

asio::awaitable<void> Uplink::moveOn(bool was_connected) {
  // Healthy: welcomed (and storing) for at least the shortest reconnect delay; the next round starts afresh.
  const bool healthy = welcomed_at_ != std::chrono::steady_clock::time_point{} &&
                       std::chrono::steady_clock::now() - welcomed_at_ >= options_.reconnect_min;
  const std::string& left = currentServer();
  const auto step = schedule_.sessionEnded(healthy);
  std::string message;
  if (options_.servers.size() > 1) {
    // The switch and its reason in one line, as operators search for it.
    message = "switching to server ";
    message += currentServer();
    message += " after: ";
    message += session_reason_;
    message += " (from ";
    message += left;
    message += ")";
  } else {
    message = (was_connected ? "disconnected from " : "connection to ") + left +
              (was_connected ? ": " : " failed: ") + session_reason_;
  }
  if (step.round_over) {
    message += options_.servers.size() > 1 ? "; every server failed in this round" : "";
    message += "; retry in ";  // appended piecewise: GCC 12 -O3 reports "lit" + std::string&& as a false -Wrestrict
    message += std::to_string(step.delay.count());
    message += " ms (attempt ";
    message += std::to_string(backoff_.attempts());
    message += ")";
  }
  logWarning(kLog, message);
  if (step.delay.count() > 0) {
    retry_timer_.expires_after(step.delay);
    co_await retry_timer_.async_wait(kNoThrow);
  }
}

asio::awaitable<void> Uplink::run() {
  const bool any_tls = std::any_of(options_.servers.begin(), options_.servers.end(),
                                   [](const std::string& url) { return url.rfind("wss://", 0) == 0; });
  if (any_tls && options_.insecure) {
    logWarning(kLog, "--insecure: the server certificate is NOT verified; anyone on the path can read and inject data");
  }
  while (!stopped_) {
    session_over_ = false;
    session_reason_.clear();
    state_ = UplinkState::connecting;
    try {
      co_await resolveAndServe();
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
    co_await moveOn(was_connected);
  }
  state_ = UplinkState::disconnected;
}

}  // namespace rams::host
