// Browser live WebSocket: subscribe/unsubscribe in, live_batch / device_update / command_update / calibration
// messages out. The send queue is bounded in messages and in bytes (this browser's and all browsers'): when a
// browser is slow, the oldest live data is dropped (status and command messages are kept), so one slow tablet
// costs at most live_queue_bytes and never stalls ingest. A browser that does not take its messages is cut, with
// a close reason the dashboard shows.
// A template on the stream (ws:// or wss://): included only by live_session_plain.cpp and live_session_tls.cpp.
#pragma once
#include <algorithm>

#include "hub.hpp"
#include "rams/server/log.hpp"
#include "sessions.hpp"

namespace rams::server::live_detail {

// A cut browser's close frame waits behind the message being written; a peer that reads nothing loses its socket
// after this.
constexpr auto kCutGrace = std::chrono::seconds(5);

template <class Stream>
class LiveSession : public WebSocketPeer, public std::enable_shared_from_this<LiveSession<Stream>> {
 public:
  LiveSession(Context& context, Stream stream, ConnectionSlot slot, std::string principal)
      : context_(context), ws_(std::move(stream)), slot_(std::move(slot)), principal_(std::move(principal)),
        cut_deadline_(ws_.get_executor()) {}

  ~LiveSession() override {
    if (accepted_) --context_.metrics.browsers;
    context_.metrics.live_queued_bytes -= queued_bytes_;
  }

  void run(Request request) {
    beast::get_lowest_layer(ws_).expires_never();
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    // Browsers only send small subscribe messages.
    ws_.read_message_max(64 * 1024);
    ws_.text(true);
    ws_.async_accept(request, [self = this->shared_from_this()](beast::error_code error) {
      if (error) return;
      self->accepted_ = true;
      ++self->context_.metrics.browsers;
      self->context_.hub->live.addBrowser(self);
      self->read();
    });
  }

  void send(std::shared_ptr<const std::string> text, bool droppable) override {
    net::post(ws_.get_executor(), [self = this->shared_from_this(), text = std::move(text), droppable] {
      self->enqueue(text, droppable);
    });
  }

  void closeGoingAway() override {
    net::post(ws_.get_executor(), [self = this->shared_from_this()] { self->closeWith(websocket::close_code::going_away); });
  }

 private:
  struct Item {
    std::shared_ptr<const std::string> text;
    bool droppable;
  };

  // Whether one more message of this size fits: in messages, in this browser's bytes and (for live data, which
  // may be dropped) in the bytes of all browsers together.
  bool fits(size_t size, bool droppable) const {
    const auto& config = context_.config;
    if (queue_.size() >= config.live_queue_messages || queued_bytes_ + size > config.live_queue_bytes) return false;
    return !droppable || context_.metrics.live_queued_bytes.load() + size <= config.live_total_bytes;
  }

  void enqueue(std::shared_ptr<const std::string> text, bool droppable) {
    if (closing_) return;
    const auto stall = std::chrono::seconds(context_.config.live_stall_timeout_s);
    if (!queue_.empty() && std::chrono::steady_clock::now() - write_started_ > stall) {
      cut("too slow: no message taken for " + std::to_string(stall.count()) + " s (--live-stall-timeout)");
      return;
    }
    // The front is being written; make room by dropping the oldest droppable items behind it.
    while (!fits(text->size(), droppable)) {
      auto victim = std::find_if(queue_.begin() + 1, queue_.end(), [](const Item& item) { return item.droppable; });
      if (victim == queue_.end()) break;
      forget(victim->text->size());
      queue_.erase(victim);
      ++context_.metrics.live_dropped;
    }
    if (!fits(text->size(), droppable)) {
      if (droppable) {
        ++context_.metrics.live_dropped;
        return;
      }
      cut("too slow: " + std::to_string(queued_bytes_) + " bytes of status messages queued (--live-queue-bytes " +
          std::to_string(context_.config.live_queue_bytes) + ")");
      return;
    }
    ++context_.metrics.live_messages;
    queued_bytes_ += text->size();
    context_.metrics.live_queued_bytes += text->size();
    queue_.push_back({std::move(text), droppable});
    if (queue_.size() == 1) writeNext();
  }

  void writeNext() {
    write_started_ = std::chrono::steady_clock::now();
    ws_.async_write(net::buffer(*queue_.front().text), [self = this->shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->forget(self->queued_bytes_);
        self->queue_.clear();
        return;
      }
      self->forget(self->queue_.front().text->size());
      self->queue_.pop_front();
      if (!self->queue_.empty()) self->writeNext();
    });
  }

  void forget(size_t bytes) {
    queued_bytes_ -= bytes;
    context_.metrics.live_queued_bytes -= bytes;
  }

  void closeWith(websocket::close_code code) {
    if (closing_ || !accepted_) return;
    closing_ = true;
    ws_.async_close(code, [self = this->shared_from_this()](beast::error_code) {});
  }

  // Closes a browser that does not keep up, saying why (the dashboard shows the reason). Its queue goes at once;
  // the close frame waits behind the message being written, so a peer that does not read at all loses its socket
  // after kCutGrace.
  void cut(const std::string& reason) {
    if (closing_ || !accepted_) return;
    ++context_.metrics.live_cut;
    log(LogLevel::warn, "browser_cut",
        {{"principal", principal_}, {"peer", slot_.address()}, {"reason", reason}, {"queued_bytes", queued_bytes_}});
    if (queue_.size() > 1) {
      for (auto it = queue_.begin() + 1; it != queue_.end(); ++it) forget(it->text->size());
      queue_.erase(queue_.begin() + 1, queue_.end());
    }
    closing_ = true;
    ws_.async_close(websocket::close_reason(websocket::close_code::policy_error, reason),
                    [self = this->shared_from_this()](beast::error_code) {});
    cut_deadline_.expires_after(kCutGrace);
    // Weak: a peer that closes in time ends the session at once, not after the grace period.
    cut_deadline_.async_wait([weak = std::weak_ptr<LiveSession>(this->shared_from_this())](beast::error_code error) {
      auto self = weak.lock();
      if (error || !self) return;
      beast::error_code ignored;
      beast::get_lowest_layer(self->ws_).socket().close(ignored);
    });
  }

  void read() {
    buffer_.clear();
    ws_.async_read(buffer_, [self = this->shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->context_.hub->live.removeBrowser(self.get());
        return;
      }
      self->onMessage();
    });
  }

  void sendError(const pj::Error& error) { enqueue(std::make_shared<const std::string>(pj::serialize(error)), false); }

  // A browser message the server will not act on: counted, and answered with an error naming why.
  void refuse(pj::ErrorCode code, std::string message, std::string field = {}) {
    ++context_.metrics.protocol_errors;
    pj::Error refusal;
    refusal.code = code;
    refusal.field = std::move(field);
    refusal.message = std::move(message);
    sendError(refusal);
  }

  void onMessage() {
    if (!ws_.got_text()) {
      refuse(pj::ErrorCode::not_allowed, "binary WebSocket messages are not part of the protocol");
      read();
      return;
    }
    const std::string_view text(static_cast<const char*>(buffer_.cdata().data()), buffer_.size());
    auto parsed = pj::parseMessage(text);
    if (auto* error = std::get_if<pj::ParseError>(&parsed)) {
      ++context_.metrics.protocol_errors;
      sendError(pj::toError(*error));
    } else if (auto* subscribe = std::get_if<pj::Subscribe>(&std::get<pj::Message>(parsed));
               subscribe && subscribe->max_rate_hz > 0 && subscribe->max_rate_hz < kMinLiveRateHz) {
      refuse(pj::ErrorCode::out_of_range,
             "max_rate_hz must be 0 (the server's default) or at least " + nlohmann::json(kMinLiveRateHz).dump() + " Hz",
             "max_rate_hz");
    } else if (subscribe) {
      if (auto refused = context_.hub->subscribe(this, subscribe->devices, subscribe->max_rate_hz); !refused.empty()) {
        log(LogLevel::warn, "subscribe_refused", {{"principal", principal_}, {"peer", slot_.address()}, {"reason", refused}});
        refuse(pj::ErrorCode::too_large, refused);
      }
    } else if (auto* unsubscribe = std::get_if<pj::Unsubscribe>(&std::get<pj::Message>(parsed))) {
      context_.hub->live.unsubscribe(this, unsubscribe->devices);
    } else {
      refuse(pj::ErrorCode::not_allowed, "browsers may send only subscribe and unsubscribe");
    }
    read();
  }

  Context& context_;
  websocket::stream<Stream> ws_;
  ConnectionSlot slot_;
  std::string principal_;
  beast::flat_buffer buffer_;
  std::deque<Item> queue_;
  size_t queued_bytes_ = 0;  // sum of the queued messages' sizes
  std::chrono::steady_clock::time_point write_started_{};  // of the message at the front of the queue
  net::steady_timer cut_deadline_;
  bool accepted_ = false;
  bool closing_ = false;
};

}  // namespace rams::server::live_detail

namespace rams::server {

template <class Stream>
void startLiveSession(Context& context, Stream stream, Request request, ConnectionSlot slot, std::string principal) {
  std::make_shared<live_detail::LiveSession<Stream>>(context, std::move(stream), std::move(slot), std::move(principal))
      ->run(std::move(request));
}

}  // namespace rams::server
