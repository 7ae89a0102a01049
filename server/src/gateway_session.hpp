// Gateway ingest: gateway_hello (token) -> welcome, then batches, status, events and command results. A batch goes
// one way (ingest.hpp): the ledger admits it, the writer stores it, and its ack is sent only after commit; when the
// writer queue is full the session stops reading (TCP backpressure reaches the gateway) instead of buffering. A
// template on the stream (ws:// or wss://): included only by gateway_session_plain.cpp and gateway_session_tls.cpp.
// Over 400 lines: one session's state on one strand, as http_session.hpp; what needs no session state is in
// ingest.cpp and gateway_records.cpp.
#pragma once
#include <chrono>

#include "gateway_records.hpp"
#include "hub.hpp"
#include "ingest.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "sessions.hpp"

namespace rams::server::gateway_detail {

// Gateways are trusted peers, but a connection that cannot keep up with its acks is closed rather than buffered.
constexpr size_t kMaxGatewayQueue = 8192;
constexpr auto kBackpressureRetry = std::chrono::milliseconds(2);

template <class Stream>
class GatewaySession : public WebSocketPeer, public std::enable_shared_from_this<GatewaySession<Stream>> {
 public:
  GatewaySession(Context& context, Stream stream, ConnectionSlot slot)
      : context_(context), ws_(std::move(stream)), slot_(std::move(slot)), retry_(ws_.get_executor()), hello_deadline_(ws_.get_executor()) {}

  ~GatewaySession() override {
    if (!gateway_id_.empty()) {
      --context_.metrics.gateways;
      log(LogLevel::info, "gateway_disconnected", {{"gateway", gateway_id_}, {"tls", kIsTls<Stream>}});
    }
  }

  void run(Request request) {
    beast::get_lowest_layer(ws_).expires_never();
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.read_message_max(context_.config.max_message_bytes);
    ws_.text(true);
    ws_.async_accept(request, [self = this->shared_from_this()](beast::error_code error) {
      if (error) return;
      // Until its gateway_hello is accepted the connection is pending: the deadline counted from accept stands,
      // so that peers which never authenticate cannot hold places.
      self->hello_deadline_.expires_at(self->slot_.handshakeDeadline());
      self->hello_deadline_.async_wait([weak = std::weak_ptr<GatewaySession>(self)](beast::error_code waited) {
        auto session = weak.lock();
        if (waited || !session || !session->gateway_id_.empty()) return;
        ++session->context_.metrics.protocol_errors;
        log(LogLevel::warn, "gateway_rejected",
            {{"peer", session->slot_.address()}, {"reason", "no gateway_hello within --handshake-timeout of accept"}});
        session->closeNow(websocket::close_code::policy_error);
      });
      self->read();
    });
  }

  void send(std::shared_ptr<const std::string> text, bool /*droppable*/) override {
    net::post(ws_.get_executor(), [self = this->shared_from_this(), text = std::move(text)] {
      if (self->closing_) return;
      if (self->queue_.size() >= kMaxGatewayQueue) {
        log(LogLevel::warn, "gateway_slow", {{"gateway", self->gateway_id_}, {"queued", self->queue_.size()}});
        self->closeWith(websocket::close_code::policy_error);
        return;
      }
      self->queue_.push_back(text);
      if (self->queue_.size() == 1) self->writeNext();
    });
  }

  void closeGoingAway() override {
    net::post(ws_.get_executor(),
              [self = this->shared_from_this()] { self->closeNow(websocket::close_code::going_away); });
  }

 private:
  // Posted, so that an error message queued just before still goes out ahead of the close frame.
  void closeWith(websocket::close_code code) {
    net::post(ws_.get_executor(), [self = this->shared_from_this(), code] { self->closeNow(code); });
  }

  void closeNow(websocket::close_code code) {
    if (closing_) return;
    closing_ = true;
    retry_.cancel();
    hello_deadline_.cancel();
    ws_.async_close(code, [self = this->shared_from_this()](beast::error_code) {});
  }

  void writeNext() {
    ws_.async_write(net::buffer(*queue_.front()), [self = this->shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->queue_.clear();
        return;
      }
      self->queue_.pop_front();
      if (!self->queue_.empty()) self->writeNext();
    });
  }

  void read() {
    buffer_.clear();
    ws_.async_read(buffer_, [self = this->shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->onClosed(error);
        return;
      }
      self->onMessage();
    });
  }

  void onClosed(const beast::error_code& error) {
    if (error == websocket::error::message_too_big) {
      ++context_.metrics.protocol_errors;
      log(LogLevel::warn, "gateway_message_too_big", {{"gateway", gateway_id_}, {"limit", context_.config.max_message_bytes}});
    }
    if (!gateway_id_.empty()) context_.hub->devices.gatewayDisconnected(gateway_id_, this);
  }

  void sendError(pj::ErrorCode code, const std::string& message, const std::string& field = "",
                 const std::string& ref = "") {
    pj::Error error;
    error.code = code;
    error.message = message;
    error.field = field;
    error.ref = ref;
    send(std::make_shared<const std::string>(pj::serialize(error)), false);
  }

  void onMessage() {
    if (!ws_.got_text()) {
      ++context_.metrics.protocol_errors;
      sendError(pj::ErrorCode::not_allowed, "binary WebSocket messages are not part of the protocol");
      if (gateway_id_.empty()) {
        closeWith(websocket::close_code::policy_error);
        return;
      }
      read();
      return;
    }
    const std::string_view text(static_cast<const char*>(buffer_.cdata().data()), buffer_.size());
    auto parsed = pj::parseMessage(text);
    if (auto* error = std::get_if<pj::ParseError>(&parsed)) {
      ++context_.metrics.protocol_errors;
      log(LogLevel::warn, "gateway_bad_message", {{"gateway", gateway_id_}, {"code", pj::name(error->code)}, {"detail", error->message}});
      send(std::make_shared<const std::string>(pj::serialize(pj::toError(*error))), false);
      if (gateway_id_.empty()) {
        closeWith(websocket::close_code::policy_error);
        return;
      }
      read();
      return;
    }
    auto& message = std::get<pj::Message>(parsed);
    if (gateway_id_.empty()) {
      onHello(message);
      return;
    }
    // A gateway speaks only for the devices it owns (DeviceRegistry::claimDevice), whatever the message.
    const std::string refused_by = std::visit(
        [this](auto& m) -> std::string {
          if constexpr (requires { m.device; }) {
            return context_.hub->devices.claimDevice(m.device, gateway_id_);
          } else {
            return "";
          }
        },
        message);
    if (!refused_by.empty()) {
      refuseDevice(message, refused_by);
      read();
      return;
    }
    std::visit([this](auto& m) { handle(m); }, message);
  }

  void refuseDevice(const pj::Message& message, const std::string& owner) {
    const std::string device = std::visit(
        [](const auto& m) -> std::string {
          if constexpr (requires { m.device; }) return m.device;
          else return "";
        },
        message);
    ++context_.metrics.protocol_errors;
    ++context_.metrics.device_claims_refused;
    // Once a minute per device: a gateway repeats a refused batch until someone acts.
    const auto now = std::chrono::steady_clock::now();
    if (auto& last = refusal_logged_[device]; now - last > std::chrono::minutes(1) || last.time_since_epoch().count() == 0) {
      last = now;
      log(LogLevel::warn, "device_claim_refused",
          {{"gateway", gateway_id_}, {"device", device}, {"owner", owner},
           {"fix", "if the device really moved: PATCH /api/v1/devices/" + device + " {\"gateway_id\": \"\"} (admin)"}});
    }
    sendError(pj::ErrorCode::not_allowed,
              "device " + device + " belongs to gateway " + owner + "; an admin can release it", "device");
  }

  void onHello(pj::Message& message) {
    auto* hello = std::get_if<pj::GatewayHello>(&message);
    if (!hello) {
      ++context_.metrics.protocol_errors;
      sendError(pj::ErrorCode::not_allowed, "the first message must be gateway_hello");
      closeWith(websocket::close_code::policy_error);
      return;
    }
    std::optional<TokenInfo> token;
    try {
      auto lease = context_.session_readers.acquire();
      token = context_.tokens.find(lease.db(), hello->token);
    } catch (const std::exception& error) {
      log(LogLevel::error, "gateway_auth_failed", {{"gateway", hello->gateway_id}, {"reason", error.what()}});
      // Not a bad token: the server could not check it. The gateway tries again after its backoff.
      sendError(pj::ErrorCode::internal, "the server cannot check tokens now (its database): try again later");
      closeWith(websocket::close_code::try_again_later);
      return;
    }
    if (!token || token->role != Role::gateway) {
      ++context_.metrics.auth_failures;
      log(LogLevel::warn, "gateway_rejected", {{"gateway", hello->gateway_id}, {"reason", "bad token"}, {"tls", kIsTls<Stream>}});
      sendError(pj::ErrorCode::unauthorized, "token is not a valid gateway token", "token");
      closeWith(websocket::close_code::policy_error);
      return;
    }
    // A gateway token is named after the one gateway id it speaks for.
    if (token->name != hello->gateway_id) {
      ++context_.metrics.auth_failures;
      log(LogLevel::warn, "gateway_rejected",
          {{"gateway", hello->gateway_id}, {"token", token->name}, {"reason", "token names another gateway id"}, {"tls", kIsTls<Stream>}});
      sendError(pj::ErrorCode::unauthorized,
                "this token speaks for gateway '" + token->name + "', not '" + hello->gateway_id + "'", "gateway_id");
      closeWith(websocket::close_code::policy_error);
      return;
    }
    if (hello->max_version < pj::kMinProtocolVersion || hello->min_version > pj::kProtocolVersion) {
      sendError(pj::ErrorCode::unsupported_version, "no protocol version in common", "max_version");
      closeWith(websocket::close_code::policy_error);
      return;
    }
    if (!slot_.become(ConnectionClass::gateway)) {
      sendError(pj::ErrorCode::busy,
                "the server's gateway budget (--max-gateway-connections " +
                    std::to_string(context_.config.max_gateway_connections) + ") is full; try again later");
      closeWith(websocket::close_code::try_again_later);
      return;
    }
    gateway_id_ = hello->gateway_id;
    hello_deadline_.cancel();
    ++context_.metrics.gateways;
    // A gateway that reconnects before its old connection timed out: the new connection wins.
    if (auto previous = context_.hub->devices.gatewayConnected(gateway_id_, this->shared_from_this())) {
      previous->closeGoingAway();
    }
    pj::Welcome welcome;
    welcome.version = std::min(hello->max_version, pj::kProtocolVersion);
    welcome.server_time_ns = nowNs();
    try {
      // What the server already has for every device the gateway owns, so it can trim its outbox.
      auto lease = context_.session_readers.acquire();
      welcome.committed = lease.db().committedFor(gateway_id_);
      for (const auto& device : welcome.committed) context_.hub->ledger.catchUp({device.device, gateway_id_}, device.seq);
    } catch (const std::exception& error) {
      log(LogLevel::error, "gateway_welcome_failed", {{"reason", error.what()}});
    }
    send(std::make_shared<const std::string>(pj::serialize(welcome)), false);
    log(LogLevel::info, "gateway_connected",
        {{"gateway", gateway_id_}, {"token", token->name}, {"software", hello->software_version}, {"tls", kIsTls<Stream>}});
    read();
  }

  // Hands a job to the writer; while the queue is full, retries without reading the next message.
  void enqueue(Writer::Job job) {
    if (context_.writer.tryPush(job)) {
      read();
      return;
    }
    ++context_.metrics.backpressure_waits;
    retry_.expires_after(kBackpressureRetry);
    retry_.async_wait([self = this->shared_from_this(), job = std::move(job)](beast::error_code error) mutable {
      if (error || self->closing_) {
        if (job.done) job.done(false, ingest::kNotQueued);
        return;
      }
      self->enqueue(std::move(job));
    });
  }

  void handle(pj::MeasurementBatch& batch) {
    context_.hub->devices.deviceOnGateway(batch.device, gateway_id_);
    if (ingest::belowDiskReserve(context_)) {
      ++context_.metrics.reserve_refused;
      sendError(pj::ErrorCode::internal,
                "the server's disk is below its free-space reserve: batch seq " + std::to_string(batch.seq) + " of " +
                    batch.device + " not stored; keep it and send it again",
                "seq");
      read();
      return;
    }
    const auto decision = context_.hub->ledger.admit({batch.device, gateway_id_}, batch.seq);
    const uint64_t committed = decision.committed_seq;
    switch (decision.admission) {
      case IngestLedger::Admission::already_committed:
        ++context_.metrics.duplicate_batches;
        send(std::make_shared<const std::string>(pj::serialize(pj::Ack{batch.device, committed})), false);
        read();
        return;
      case IngestLedger::Admission::in_flight:
        ++context_.metrics.duplicate_batches;  // its ack follows the commit already under way
        read();
        return;
      case IngestLedger::Admission::gap:
        // Not stored: storing it would let a later ack step over the missing batch. The gateway resends in order.
        ++context_.metrics.seq_refused;
        log(LogLevel::warn, "batch_out_of_order",
            {{"gateway", gateway_id_}, {"device", batch.device}, {"seq", batch.seq}, {"committed", committed}});
        sendError(pj::ErrorCode::invalid_value,
                  "batch seq " + std::to_string(batch.seq) + " of " + batch.device + " skips a batch: committed up to " +
                      std::to_string(committed) + ", expected the next one after those on the way",
                  "seq");
        read();
        return;
      case IngestLedger::Admission::too_far:
        ++context_.metrics.seq_refused;
        ++context_.metrics.protocol_errors;
        log(LogLevel::warn, "batch_seq_too_far",
            {{"gateway", gateway_id_}, {"device", batch.device}, {"seq", batch.seq}, {"committed", committed},
             {"max_seq_ahead", context_.config.max_seq_ahead}});
        sendError(pj::ErrorCode::out_of_range,
                  "batch seq " + std::to_string(batch.seq) + " of " + batch.device + " is more than " +
                      std::to_string(context_.config.max_seq_ahead) + " past the committed " +
                      std::to_string(committed) + "; connection closed",
                  "seq");
        closeWith(websocket::close_code::policy_error);
        return;
      case IngestLedger::Admission::accept:
        break;
    }
    context_.hub->batchAccepted(batch);
    enqueue(ingest::storeBatch(context_, std::move(batch), gateway_id_, decision.epoch));
  }

  void handle(pj::DeviceHello& hello) {
    context_.hub->devices.deviceHello(hello, gateway_id_);
    log(LogLevel::info, "device_hello", {{"gateway", gateway_id_}, {"device", hello.device}, {"firmware", hello.firmware_version}});
    enqueue(records::deviceHello(hello, gateway_id_));
  }

  void handle(pj::DeviceStatus& status) {
    if (context_.hub->devices.deviceStatus(status, gateway_id_)) {
      enqueue(records::linkChanged(status));
      return;
    }
    read();
  }

  void handle(pj::CalibrationProgress& progress) {
    context_.hub->live.publish(progress.device, progress, false);
    read();
  }

  void handle(pj::CalibrationResult& result) {
    context_.hub->live.publish(result.device, result, false);
    // A proposal is not in use yet: the device measures about the new axis only once it is applied.
    if (result.state == pj::CalibrationState::applied) context_.hub->devices.deviceCalibrated(result.device, result.axis);
    log(LogLevel::info, "calibration_result",
        {{"device", result.device}, {"state", pj::name(result.state)}, {"reason", result.reason}, {"weak", result.weak}});
    enqueue(records::calibration(result, gateway_id_));
  }

  void handle(pj::Event& event) {
    log(LogLevel::info, "device_event",
        {{"device", event.device}, {"kind", pj::name(event.kind)}, {"code", event.code}, {"count", event.count}});
    enqueue(records::deviceEvent(event));
  }

  void handle(pj::CommandResult& result) {
    if (!context_.hub->commands.result(result, gateway_id_)) {
      ++context_.metrics.protocol_errors;
      log(LogLevel::warn, "command_result_refused", {{"gateway", gateway_id_}, {"command", result.id}});
      sendError(pj::ErrorCode::not_allowed, "command " + result.id + " was not sent to this gateway", "id", result.id);
    }
    read();
  }

  template <class Other>
  void handle(Other&) {
    ++context_.metrics.protocol_errors;
    sendError(pj::ErrorCode::not_allowed, "this message type is not sent by a gateway");
    read();
  }

  std::map<std::string, std::chrono::steady_clock::time_point> refusal_logged_;  // device -> last log
  Context& context_;
  websocket::stream<Stream> ws_;
  ConnectionSlot slot_;
  net::steady_timer retry_;
  net::steady_timer hello_deadline_;
  beast::flat_buffer buffer_;
  std::deque<std::shared_ptr<const std::string>> queue_;
  std::string gateway_id_;
  bool closing_ = false;
};

}  // namespace rams::server::gateway_detail

namespace rams::server {

template <class Stream>
void startGatewaySession(Context& context, Stream stream, Request request, ConnectionSlot slot) {
  std::make_shared<gateway_detail::GatewaySession<Stream>>(context, std::move(stream), std::move(slot))
      ->run(std::move(request));
}

}  // namespace rams::server
