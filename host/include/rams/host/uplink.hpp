#pragma once
// WebSocket client to the RAMS server (ws:// or wss://). Sends gateway_hello with the token, waits for welcome,
// then streams the outbox per device in seq order with a bounded in-flight window while reading acks and
// commands. Every wait has a deadline (connect, TLS and WebSocket handshake, welcome, each write, server
// silence via keep-alive pings, acks); any failure closes the connection and goes to the next server of the list
// (wrapping): at once to each other server, with exponential backoff and full jitter once every server of a round
// failed (FailoverSchedule). Unacknowledged batches stay in the outbox and go again to whichever server is next;
// its welcome trims them. Single-threaded.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "rams/host/backoff.hpp"
#include "rams/host/outbox.hpp"
#include "rams/host/uplink_options.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host {

class UplinkHandler {
 public:
  /// The server accepted the gateway; queue device_hello etc. now (before any batch is sent).
  virtual void onUplinkConnected() = 0;
  virtual void onUplinkDisconnected(const std::string& reason) = 0;
  virtual void onCommand(const proto::json::Command& command) = 0;

 protected:
  ~UplinkHandler() = default;
};

enum class UplinkState { disconnected, connecting, connected };
const char* name(UplinkState state);

class Uplink {
 public:
  Uplink(boost::asio::io_context& io, UplinkOptions options, Outbox& outbox, UplinkHandler& handler);
  Uplink(const Uplink&) = delete;
  Uplink& operator=(const Uplink&) = delete;

  boost::asio::awaitable<void> run();
  /// Sends a close frame if connected and stops reconnecting.
  void stop();

  /// Queues one non-batch message. `durable_across_reconnect` keeps it queued when the link drops
  /// (command results); others (status, hellos) are regenerated on reconnect and dropped with the link.
  void sendControl(std::string text, bool durable_across_reconnect);
  /// New outbox rows or events: wake the writer.
  void notify();

  UplinkState state() const { return state_; }
  /// The server being tried or talked to, the configured list, and how often the uplink moved to another server.
  const std::string& currentServer() const { return options_.servers[schedule_.current()]; }
  const std::vector<std::string>& servers() const { return options_.servers; }
  std::uint64_t failovers() const { return schedule_.failovers(); }
  std::uint64_t connects() const { return connects_; }
  std::uint64_t batchesSent() const { return batches_sent_; }
  std::int64_t lastAckUtcNs() const { return last_ack_utc_ns_; }
  std::uint64_t lastAckSeq(const std::string& device) const;
  std::uint64_t controlDropped() const { return control_dropped_; }
  const std::string& lastError() const { return last_error_; }

 private:
  struct Flight {
    std::uint64_t sent_seq = 0;  // highest seq written on this connection
    std::deque<std::pair<std::uint64_t, std::chrono::steady_clock::time_point>> unacked;
  };
  struct Control {
    std::string text;
    bool durable;
  };
  using Endpoints = boost::asio::ip::tcp::resolver::results_type;

  // Stream-type dependent parts, one translation unit per stream type (uplink_plain.cpp, uplink_tls.cpp).
  boost::asio::awaitable<void> servePlain(const Endpoints& endpoints, const ServerAddress& address);
  boost::asio::awaitable<void> serveTls(const Endpoints& endpoints, const ServerAddress& address);
  /// TCP connect, `secure` (the TLS handshake, or nothing), WebSocket handshake, then serve(), each with its deadline.
  template <class Ws, class SecureStep>
  boost::asio::awaitable<void> connectAndServe(Ws& ws, const Endpoints& endpoints, const ServerAddress& address,
                                               SecureStep secure);
  template <class Ws> boost::asio::awaitable<void> serve(Ws& ws);
  template <class Ws> boost::asio::awaitable<void> readLoop(Ws& ws);
  template <class Ws> boost::asio::awaitable<void> writeLoop(Ws& ws);
  template <class Ws> boost::asio::awaitable<void> watchdog(Ws& ws);
  template <class Ws> boost::asio::awaitable<bool> write(Ws& ws, const std::string& text);

  // Stream-independent parts (uplink.cpp).
  boost::asio::awaitable<void> resolveAndServe();
  /// Resets the per-connection state and returns the gateway_hello to send first.
  std::string startSession();
  /// Why the session must end now (welcome, write or ack deadline passed), if it must.
  std::optional<std::string> expiredDeadline() const;
  /// Turns outbox drops into durable events (sent like any other event).
  void reportDrops();
  void handleMessage(const std::string& text);
  void acknowledge(const std::string& device, std::uint64_t seq);
  /// The welcome says the server holds the device's batches only up to `committed`, below what was acknowledged
  /// and deleted here: those seqs go again as empty batches, reported by a batches_lost event.
  void resendLostAsEmpty(const std::string& device, std::uint64_t committed);
  void endSession(const std::string& reason);
  /// After a session: logs why and where next, waits as the schedule says.
  boost::asio::awaitable<void> moveOn(bool was_connected);

  boost::asio::io_context& io_;
  UplinkOptions options_;
  Outbox& outbox_;
  UplinkHandler& handler_;
  Backoff backoff_;
  FailoverSchedule schedule_;
  boost::asio::steady_timer wake_;
  boost::asio::steady_timer retry_timer_;
  UplinkState state_ = UplinkState::disconnected;
  bool stopped_ = false;
  bool session_over_ = false;
  bool welcomed_ = false;
  // The server refused to store a batch (disk full, below its reserve): reconnects back off until an ack says
  // it stores again, instead of starting over at reconnect_min with each welcome.
  bool storage_refused_ = false;
  bool drop_report_failed_ = false;  // logged once until a report is written
  std::string session_reason_;
  std::string last_error_;
  std::chrono::steady_clock::time_point welcome_deadline_{};
  std::chrono::steady_clock::time_point welcomed_at_{};
  std::chrono::steady_clock::time_point write_started_{};
  bool writing_ = false;
  std::map<std::string, Flight> flights_;
  std::int64_t last_event_sent_ = 0;  // outbox event id, per connection
  std::map<std::string, std::uint64_t> last_ack_seq_;
  std::deque<Control> control_;
  std::uint64_t connects_ = 0;
  std::uint64_t batches_sent_ = 0;
  std::uint64_t control_dropped_ = 0;
  std::int64_t last_ack_utc_ns_ = 0;
};

}  // namespace rams::host
