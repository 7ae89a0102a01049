#include "nats_bus.hpp"

#include <nats/nats.h>

#include <algorithm>
#include <cstdlib>
#include <stdexcept>

#include "rams/server/log.hpp"

namespace rams::server {

namespace {

// The header naming the instance that sent a message (NatsBus::instance()).
constexpr const char* kInstanceHeader = "Rams-Instance";
// The attempt of a durable message sent again (2..kDurableAttempts; absent on the first).
constexpr const char* kAttemptHeader = "Rams-Attempt";
// A node that stops answering pings (a hung host, a cut network: a killed process is seen at once) is given up
// after kPingsOut unanswered pings kPingInterval apart, and the connection moves to another node.
constexpr int64_t kPingIntervalMs = 2000;
constexpr int kPingsOut = 2;
// libnats' own buffer per subscription before it reports a slow consumer (our handler only queues).
constexpr int kSubscriptionPendingMessages = 65'536;
constexpr int kSubscriptionPendingBytes = 64 << 20;
// Drops and publish failures are logged at most this often, with the count since the last record.
constexpr auto kDropLogInterval = std::chrono::seconds(10);

// libnats returns null for text it does not have.
std::string text(const char* maybe) { return maybe ? maybe : ""; }

void check(natsStatus status, const std::string& what) {
  if (status != NATS_OK) throw std::runtime_error(what + ": " + natsStatus_GetText(status));
}

std::string connectedUrl(natsConnection* nc) {
  char buffer[256] = {};
  if (natsConnection_GetConnectedUrl(nc, buffer, sizeof buffer) != NATS_OK) return "";
  return buffer;
}

}  // namespace

struct NatsCallbacks {
  static void message(natsConnection*, natsSubscription*, natsMsg* msg, void* closure) {
    auto& subscription = *static_cast<NatsBus::Subscription*>(closure);
    NatsBus& bus = *subscription.bus;
    const char* origin = nullptr;
    if (natsMsgHeader_Get(msg, kInstanceHeader, &origin) != NATS_OK) origin = "";
    if (bus.instance_ != origin) {
      const int length = natsMsg_GetDataLength(msg);  // 0: maybe no data pointer at all
      NatsBus::Message message{natsMsg_GetSubject(msg),
                               length > 0 ? std::string(natsMsg_GetData(msg), static_cast<size_t>(length)) : std::string(),
                               origin, {}};
      const char** keys = nullptr;
      int count = 0;
      if (natsMsgHeader_Keys(msg, &keys, &count) == NATS_OK) {
        for (int i = 0; i < count; ++i) {
          const char* value = nullptr;
          const std::string_view key = keys[i];
          if (key != kInstanceHeader && key != kAttemptHeader && natsMsgHeader_Get(msg, keys[i], &value) == NATS_OK)
            message.headers[keys[i]] = value;
        }
        std::free(static_cast<void*>(keys));
      }
      bus.enqueue(subscription, std::move(message));
    }
    natsMsg_Destroy(msg);
  }
  // Every durable publish ends here: confirmed (pa), or not stored in time or refused (pae): sent again, up to
  // kDurableAttempts, then counted as failed. The handler owns msg.
  static void durablePublished(jsCtx*, natsMsg* msg, jsPubAck*, jsPubAckErr* failure, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    if (!failure) {
      natsMsg_Destroy(msg);
      return;
    }
    const char* attempt_text = nullptr;
    const int attempt = natsMsgHeader_Get(msg, kAttemptHeader, &attempt_text) == NATS_OK ? std::atoi(attempt_text) : 1;
    if (attempt < NatsBus::kDurableAttempts && !bus.closing_) {
      bus.resendDurable(msg, attempt + 1);
      return;
    }
    ++bus.stats_.durable_failed;
    bus.noteDropped("nats_durable_publish_failed",
                    text(natsMsg_GetSubject(msg)) + " after " + std::to_string(attempt) + " attempts: " +
                        (failure->ErrText ? text(failure->ErrText) : text(natsStatus_GetText(failure->Err))));
    natsMsg_Destroy(msg);
  }
  static void connected(natsConnection* nc, void* closure) {  // the first connect, after start() found no node
    auto& bus = *static_cast<NatsBus*>(closure);
    bus.stats_.connected = 1;
    log(LogLevel::info, "nats_connected", {{"url", connectedUrl(nc)}, {"instance", bus.instance_}});
    bus.scheduleDurableSetup(std::chrono::milliseconds(0));
  }
  static void disconnected(natsConnection*, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    if (bus.stats_.connected.exchange(0) == 1) ++bus.stats_.disconnects;
    if (!bus.closing_) {
      log(LogLevel::warn, "nats_lost", {{"instance", bus.instance_}, {"next", "reconnecting to any node of --nats"}});
    }
  }
  static void reconnected(natsConnection* nc, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    bus.stats_.connected = 1;
    ++bus.stats_.reconnects;
    log(LogLevel::info, "nats_reconnected", {{"url", connectedUrl(nc)}, {"instance", bus.instance_}});
    if (!bus.durableReady()) bus.scheduleDurableSetup(std::chrono::milliseconds(0));
  }
  static void closed(natsConnection*, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    bus.stats_.connected = 0;
    {
      std::lock_guard lock(bus.closed_mutex_);
      bus.closed_ = true;
    }
    bus.closed_cv_.notify_all();
  }
  static void subscriptionComplete(void* closure) {
    auto& bus = *static_cast<NatsBus::Subscription*>(closure)->bus;
    {
      std::lock_guard lock(bus.closed_mutex_);
      ++bus.subscriptions_completed_;
    }
    bus.closed_cv_.notify_all();
  }
  static void error(natsConnection*, natsSubscription* sub, natsStatus status, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    if (status == NATS_SLOW_CONSUMER) {
      bus.noteDropped("nats_slow_consumer");
    } else {
      // Not the subscription's subject: libnats may report on one it is replacing (natsSubscription_GetSubject
      // on it is not safe).
      log(LogLevel::warn, "nats_error", {{"reason", natsStatus_GetText(status)}, {"on_subscription", sub != nullptr},
                                         {"last_error", text(nats_GetLastError(nullptr))}});
    }
  }
};

NatsBus::NatsBus(net::io_context& io, std::vector<std::string> urls, std::string instance)
    : strand_(net::make_strand(io)),
      urls_(std::move(urls)),
      instance_(std::move(instance)),
      setup_strand_(net::make_strand(io)),
      setup_timer_(setup_strand_) {
  if (urls_.empty()) throw std::invalid_argument("NatsBus needs at least one NATS URL");
}

NatsBus::~NatsBus() {
  close(std::chrono::milliseconds(0));
  if (options_) natsOptions_Destroy(options_);
}

void NatsBus::subscribe(const std::string& subject, Handler handler) {
  if (connection_) throw std::logic_error("NatsBus::subscribe after start");
  auto subscription = std::make_unique<Subscription>();
  subscription->bus = this;
  subscription->subject = subject;
  subscription->handler = std::move(handler);
  subscriptions_.push_back(std::move(subscription));
}

void NatsBus::durableStream(DurableStream stream) {
  if (connection_) throw std::logic_error("NatsBus::durableStream after start");
  stream_ = std::move(stream);
}

void NatsBus::subscribeDurable(const std::string& subject, Handler handler) {
  if (connection_) throw std::logic_error("NatsBus::subscribeDurable after start");
  if (!stream_) throw std::logic_error("NatsBus::subscribeDurable without durableStream");
  subscribe(subject, std::move(handler));
  subscriptions_.back()->durable = true;
}

void NatsBus::start() {
  std::string joined;
  for (const auto& url : urls_) joined += (joined.empty() ? "" : ",") + url;
  const std::string where = "NATS " + joined;
  check(natsOptions_Create(&options_), where);
  std::vector<const char*> servers;
  for (const auto& url : urls_) servers.push_back(url.c_str());
  check(natsOptions_SetServers(options_, servers.data(), static_cast<int>(servers.size())), where + " (--nats)");
  check(natsOptions_SetName(options_, ("rams-server " + instance_).c_str()), where);
  check(natsOptions_SetTimeout(options_, kConnectTimeout.count()), where);
  // Reconnects forever, each node at most every kReconnectWait: the cluster coming back must find the server.
  check(natsOptions_SetAllowReconnect(options_, true), where);
  check(natsOptions_SetMaxReconnect(options_, -1), where);
  check(natsOptions_SetReconnectWait(options_, kReconnectWait.count()), where);
  check(natsOptions_SetReconnectBufSize(options_, kReconnectBufferBytes), where);
  check(natsOptions_SetPingInterval(options_, kPingIntervalMs), where);
  check(natsOptions_SetMaxPingsOut(options_, kPingsOut), where);
  check(natsOptions_SetNoEcho(options_, true), where);  // the cluster does not send us back what we publish
  check(natsOptions_SetDisconnectedCB(options_, NatsCallbacks::disconnected, this), where);
  check(natsOptions_SetReconnectedCB(options_, NatsCallbacks::reconnected, this), where);
  check(natsOptions_SetClosedCB(options_, NatsCallbacks::closed, this), where);
  check(natsOptions_SetErrorHandler(options_, NatsCallbacks::error, this), where);
  check(natsOptions_SetRetryOnFailedConnect(options_, true, NatsCallbacks::connected, this), where);
  const natsStatus status = natsConnection_Connect(&connection_, options_);
  if (status != NATS_OK && status != NATS_NOT_YET_CONNECTED) check(status, where + " connect");
  if (status == NATS_OK) {
    stats_.connected = 1;
    log(LogLevel::info, "nats_connected", {{"url", connectedUrl(connection_)}, {"instance", instance_}});
  } else {
    log(LogLevel::warn, "nats_unreachable", {{"urls", joined}, {"next", "retrying in the background; single-node until then"}});
  }
  for (auto& subscription : subscriptions_) {
    if (subscription->durable) continue;  // on JetStream, once connected (setUpDurable)
    check(natsConnection_Subscribe(&subscription->sub, connection_, subscription->subject.c_str(), NatsCallbacks::message,
                                   subscription.get()),
          where + " subscribe " + subscription->subject);
    check(natsSubscription_SetPendingLimits(subscription->sub, kSubscriptionPendingMessages, kSubscriptionPendingBytes),
          where + " subscribe " + subscription->subject);
    check(natsSubscription_SetOnCompleteCB(subscription->sub, NatsCallbacks::subscriptionComplete, subscription.get()),
          where + " subscribe " + subscription->subject);
    ++subscriptions_made_;
  }
  if (status == NATS_OK) scheduleDurableSetup(std::chrono::milliseconds(0));
}

void NatsBus::scheduleDurableSetup(std::chrono::milliseconds after) {
  if (!stream_) return;
  net::post(setup_strand_, [this, after] {
    if (closing_ || durableReady()) return;
    setup_timer_.expires_after(after);
    setup_timer_.async_wait([this](const boost::system::error_code& error) {
      if (error || closing_ || durableReady()) return;
      if (!setUpDurable()) scheduleDurableSetup(kDurableRetry);
    });
  });
}

bool NatsBus::setUpDurable() {
  std::lock_guard setup(setup_mutex_);
  if (closing_ || !connection_) return false;
  const DurableStream& spec = *stream_;
  auto failed = [&](const char* step, natsStatus status, jsErrCode code) {
    log(LogLevel::warn, "nats_durable_unavailable",
        {{"step", step}, {"stream", spec.name}, {"reason", natsStatus_GetText(status)}, {"jetstream_code", static_cast<int>(code)},
         {"last_error", text(nats_GetLastError(nullptr))},
         {"next", "retrying every second; commands to devices of other instances fail meanwhile"}});
    return false;
  };
  if (!js_) {
    jsOptions options;
    jsOptions_Init(&options);
    options.Wait = kDurableApiWait.count();
    options.PublishAsync.MaxPending = kDurableInFlight;
    options.PublishAsync.StallWait = kDurableStall.count();
    options.PublishAsync.AckHandler = NatsCallbacks::durablePublished;
    options.PublishAsync.AckHandlerClosure = this;
    if (const natsStatus status = natsConnection_JetStream(&js_, connection_, &options); status != NATS_OK) {
      js_ = nullptr;
      return failed("context", status, static_cast<jsErrCode>(0));
    }
  }
  // The stream: created, or brought to this configuration (another instance, or an older one, made it).
  jsStreamConfig config;
  jsStreamConfig_Init(&config);
  const char* subjects[] = {spec.subjects.c_str()};
  config.Name = spec.name.c_str();
  config.Subjects = subjects;
  config.SubjectsLen = 1;
  config.Storage = js_FileStorage;
  config.Discard = js_DiscardOld;
  config.MaxAge = std::chrono::duration_cast<std::chrono::nanoseconds>(spec.max_age).count();
  config.MaxMsgs = spec.max_messages;
  config.MaxBytes = spec.max_bytes;
  // JetStream refuses a duplicate window longer than the messages are kept.
  config.Duplicates = std::chrono::duration_cast<std::chrono::nanoseconds>(std::min(spec.duplicate_window, spec.max_age)).count();
  int replicas = spec.replicas;
  for (int attempt = 0;; ++attempt) {
    config.Replicas = replicas;
    jsStreamInfo* info = nullptr;
    jsErrCode code = static_cast<jsErrCode>(0);
    natsStatus status = js_AddStream(&info, js_, &config, nullptr, &code);
    if (status != NATS_OK && code == JSStreamNameExistErr) status = js_UpdateStream(&info, js_, &config, nullptr, &code);
    if (status == NATS_OK && info && first_seq_ == 0) first_seq_ = info->State.LastSeq + 1;
    if (info) jsStreamInfo_Destroy(info);
    if (status == NATS_OK) break;
    const bool too_many_replicas = code == JSStreamReplicasNotSupportedErr || code == JSInsufficientResourcesErr ||
                                   code == JSClusterNoPeersErr;
    if (!too_many_replicas || replicas == 1 || attempt > 0) return failed("stream", status, code);
    log(LogLevel::warn, "nats_durable_replicas",
        {{"stream", spec.name}, {"asked", replicas}, {"given", 1}, {"reason", "the NATS server is not a cluster of that size"}});
    replicas = 1;
  }
  for (auto& subscription : subscriptions_) {
    if (subscription->durable && !subscription->sub && !subscribeDurableNow(*subscription)) return false;
  }
  stats_.durable_ready = 1;
  log(LogLevel::info, "nats_durable_ready", {{"stream", spec.name}, {"subjects", spec.subjects}, {"replicas", replicas},
                                             {"instance", instance_}});
  return true;
}

bool NatsBus::subscribeDurableNow(Subscription& subscription) {
  jsSubOptions options;
  jsSubOptions_Init(&options);
  options.Stream = stream_->name.c_str();
  options.Ordered = true;
  options.Config.Heartbeat = std::chrono::duration_cast<std::chrono::nanoseconds>(kDurableHeartbeat).count();
  // From the first message stored after the stream was set up. By sequence, never by start time: libnats 3.4
  // remakes an ordered consumer after a gap (a missed heartbeat: its node died) from the next sequence but keeps
  // the start time too, which the server refuses, so the consumer would never recover.
  options.Config.DeliverPolicy = js_DeliverByStartSequence;
  options.Config.OptStartSeq = first_seq_;
  jsErrCode code = static_cast<jsErrCode>(0);
  natsSubscription* sub = nullptr;
  const natsStatus status = js_Subscribe(&sub, js_, subscription.subject.c_str(), NatsCallbacks::message, &subscription,
                                         nullptr, &options, &code);
  if (status != NATS_OK) {
    log(LogLevel::warn, "nats_durable_unavailable",
        {{"step", "subscribe"}, {"subject", subscription.subject}, {"reason", natsStatus_GetText(status)},
         {"jetstream_code", static_cast<int>(code)}, {"next", "retrying every second"}});
    return false;
  }
  natsSubscription_SetPendingLimits(sub, kSubscriptionPendingMessages, kSubscriptionPendingBytes);
  natsSubscription_SetOnCompleteCB(sub, NatsCallbacks::subscriptionComplete, &subscription);
  subscription.sub = sub;
  ++subscriptions_made_;
  return true;
}

void NatsBus::resendDurable(natsMsg* msg, int attempt) {
  natsMsgHeader_Set(msg, kAttemptHeader, std::to_string(attempt).c_str());
  auto timer = std::make_shared<net::steady_timer>(setup_strand_, kDurableResend);
  timer->async_wait([this, msg, attempt, timer](const boost::system::error_code&) {
    natsMsg* owned = msg;
    // Its message id is a header of it already.
    const auto status = static_cast<natsStatus>(sendDurable(&owned, nullptr));
    if (owned) {  // not taken: failed for good
      ++stats_.durable_failed;
      noteDropped("nats_durable_publish_failed", text(natsMsg_GetSubject(owned)) + " at attempt " +
                                                     std::to_string(attempt) + ": " + natsStatus_GetText(status));
      natsMsg_Destroy(owned);
    }
  });
}

namespace {

natsStatus createMessage(natsMsg** msg, const std::string& subject, const std::string& data,
                         const NatsBus::Headers& headers, const std::string& instance) {
  natsStatus status = natsMsg_Create(msg, subject.c_str(), nullptr, data.data(), static_cast<int>(data.size()));
  if (status == NATS_OK) status = natsMsgHeader_Set(*msg, kInstanceHeader, instance.c_str());
  for (const auto& [key, value] : headers) {
    if (status == NATS_OK) status = natsMsgHeader_Set(*msg, key.c_str(), value.c_str());
  }
  return status;
}

}  // namespace

bool NatsBus::publish(const std::string& subject, const std::string& data, const Headers& headers) {
  if (closing_) return false;  // shutting down: not a failure
  natsMsg* msg = nullptr;
  natsStatus status = createMessage(&msg, subject, data, headers, instance_);
  if (status == NATS_OK) {
    std::lock_guard lock(connection_mutex_);
    status = connection_ && !closing_ ? natsConnection_PublishMsg(connection_, msg) : NATS_CONNECTION_CLOSED;
  }
  natsMsg_Destroy(msg);
  if (status != NATS_OK) {
    ++stats_.publish_failed;
    noteDropped("nats_publish_failed", subject + ": " + natsStatus_GetText(status));
    return false;
  }
  ++stats_.published;
  return true;
}

bool NatsBus::publishDurable(const std::string& subject, const std::string& data, const Headers& headers,
                             const std::string& message_id) {
  if (closing_) return false;
  natsMsg* msg = nullptr;
  natsStatus status = createMessage(&msg, subject, data, headers, instance_);
  if (status == NATS_OK) status = static_cast<natsStatus>(sendDurable(&msg, message_id.c_str()));
  if (msg) natsMsg_Destroy(msg);
  if (status != NATS_OK) {
    ++stats_.durable_failed;
    noteDropped("nats_durable_publish_failed", subject + ": " + natsStatus_GetText(status));
    return false;
  }
  ++stats_.durable_published;
  return true;
}

int NatsBus::sendDurable(natsMsg** msg, const char* message_id) {
  jsPubOptions options;
  jsPubOptions_Init(&options);
  options.MsgId = message_id;
  options.MaxWait = kDurableAckWait.count();
  std::lock_guard lock(connection_mutex_);
  // On success libnats owns the message (*msg is set to null).
  return durableReady() && !closing_ ? js_PublishMsgAsync(js_, msg, &options) : NATS_NOT_YET_CONNECTED;
}

void NatsBus::enqueue(Subscription& subscription, Message message) {
  {
    std::lock_guard lock(queue_mutex_);
    if (queue_.size() < kQueueMessages) {
      // One drain posted per empty -> non-empty change: it takes everything queued until it runs.
      if (queue_.empty()) net::post(strand_, [this] { drain(); });
      queue_.emplace_back(&subscription, std::move(message));
      return;
    }
  }
  ++stats_.dropped;
  noteDropped("nats_queue_full");
}

void NatsBus::drain() {
  std::deque<std::pair<Subscription*, Message>> batch;
  {
    std::lock_guard lock(queue_mutex_);
    batch.swap(queue_);
  }
  for (auto& [subscription, message] : batch) {
    ++stats_.received;
    const std::string refused = subscription->handler(message);
    if (!refused.empty()) {
      ++stats_.refused;
      noteDropped("nats_message_refused", message.subject + " from " + message.origin + ": " + refused);
    }
  }
}

void NatsBus::noteDropped(const char* event, const std::string& detail) {
  std::lock_guard lock(drop_log_mutex_);
  ++drops_since_log_;
  const auto now = std::chrono::steady_clock::now();
  if (now - last_drop_log_ < kDropLogInterval) return;
  log(LogLevel::warn, event,
      {{"count_since_last_log", drops_since_log_}, {"instance", instance_},
       {"next_log", "at most every 10 s"}, {"dropped_total", stats_.dropped.load()},
       {"publish_failed_total", stats_.publish_failed.load()}, {"refused_total", stats_.refused.load()},
       {"last", detail}});
  last_drop_log_ = now;
  drops_since_log_ = 0;
}

void NatsBus::close(std::chrono::milliseconds timeout) {
  if (!connection_ || closing_.exchange(true)) return;  // connection_ changes only here and in start()
  if (stream_) net::post(setup_strand_, [this] { setup_timer_.cancel(); });
  std::lock_guard setup(setup_mutex_);  // a setup under way ends first (it sees closing_ before its next step)
  // Drain: no new messages for the subscriptions, those received handed over, what was published flushed. A zero
  // timeout closes at once (libnats would take it as no limit).
  if (timeout.count() > 0 && natsConnection_DrainTimeout(connection_, timeout.count()) == NATS_OK) {
    std::unique_lock lock(closed_mutex_);
    closed_cv_.wait_for(lock, timeout + std::chrono::milliseconds(500), [&] { return closed_; });
  }
  std::lock_guard lock(connection_mutex_);
  natsConnection_Close(connection_);  // a no-op when the drain closed it already
  {
    // libnats runs the closed callback and the subscriptions' last message callbacks on its own threads, after
    // Close returns: this object must outlive them (bounded: a wedged library thread cannot stop the shutdown).
    std::unique_lock closed(closed_mutex_);
    if (!closed_cv_.wait_for(closed, kCallbacksDone, [&] { return closed_ && subscriptions_completed_ == subscriptions_made_; })) {
      log(LogLevel::warn, "nats_close_slow", {{"instance", instance_}, {"waited_ms", kCallbacksDone.count()}});
    }
  }
  for (auto& subscription : subscriptions_) {
    if (subscription->sub) natsSubscription_Destroy(subscription->sub);
    subscription->sub = nullptr;
  }
  if (js_) jsCtx_Destroy(js_);
  js_ = nullptr;
  natsConnection_Destroy(connection_);
  connection_ = nullptr;
  log(LogLevel::info, "nats_closed", {{"instance", instance_}, {"published", stats_.published.load()},
                                      {"received", stats_.received.load()}, {"dropped", stats_.dropped.load()}});
}

}  // namespace rams::server
