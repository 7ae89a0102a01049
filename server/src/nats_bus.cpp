#include "nats_bus.hpp"

#include <nats/nats.h>

#include <stdexcept>

#include "rams/server/log.hpp"

namespace rams::server {

namespace {

// The header naming the instance that sent a message (NatsBus::instance()).
constexpr const char* kInstanceHeader = "Rams-Instance";
// A node that stops answering pings (a hung host, a cut network: a killed process is seen at once) is given up
// after kPingsOut unanswered pings kPingInterval apart, and the connection moves to another node.
constexpr int64_t kPingIntervalMs = 2000;
constexpr int kPingsOut = 2;
// libnats' own buffer per subscription before it reports a slow consumer (our handler only queues).
constexpr int kSubscriptionPendingMessages = 65'536;
constexpr int kSubscriptionPendingBytes = 64 << 20;
// Drops and publish failures are logged at most this often, with the count since the last record.
constexpr auto kDropLogInterval = std::chrono::seconds(10);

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
      NatsBus::Message message{natsMsg_GetSubject(msg), std::string(natsMsg_GetData(msg), static_cast<size_t>(natsMsg_GetDataLength(msg))),
                               origin};
      bus.enqueue(subscription, std::move(message));
    }
    natsMsg_Destroy(msg);
  }
  static void connected(natsConnection* nc, void* closure) {  // the first connect, after start() found no node
    auto& bus = *static_cast<NatsBus*>(closure);
    bus.stats_.connected = 1;
    log(LogLevel::info, "nats_connected", {{"url", connectedUrl(nc)}, {"instance", bus.instance_}});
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
  static void error(natsConnection*, natsSubscription*, natsStatus status, void* closure) {
    auto& bus = *static_cast<NatsBus*>(closure);
    if (status == NATS_SLOW_CONSUMER) {
      bus.noteDropped("nats_slow_consumer");
    } else {
      log(LogLevel::warn, "nats_error", {{"reason", natsStatus_GetText(status)}});
    }
  }
};

NatsBus::NatsBus(net::io_context& io, std::vector<std::string> urls, std::string instance)
    : strand_(net::make_strand(io)), urls_(std::move(urls)), instance_(std::move(instance)) {
  if (urls_.empty()) throw std::invalid_argument("NatsBus needs at least one NATS URL");
}

NatsBus::~NatsBus() {
  close(std::chrono::milliseconds(0));
  if (options_) natsOptions_Destroy(options_);
}

void NatsBus::subscribe(const std::string& subject, Handler handler) {
  if (connection_) throw std::logic_error("NatsBus::subscribe after start");
  subscriptions_.push_back(std::make_unique<Subscription>(Subscription{this, subject, std::move(handler)}));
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
    check(natsConnection_Subscribe(&subscription->sub, connection_, subscription->subject.c_str(), NatsCallbacks::message,
                                   subscription.get()),
          where + " subscribe " + subscription->subject);
    check(natsSubscription_SetPendingLimits(subscription->sub, kSubscriptionPendingMessages, kSubscriptionPendingBytes),
          where + " subscribe " + subscription->subject);
    check(natsSubscription_SetOnCompleteCB(subscription->sub, NatsCallbacks::subscriptionComplete, subscription.get()),
          where + " subscribe " + subscription->subject);
  }
}

bool NatsBus::publish(const std::string& subject, const std::string& data) {
  if (closing_) return false;  // shutting down: not a failure
  natsMsg* msg = nullptr;
  natsStatus status = natsMsg_Create(&msg, subject.c_str(), nullptr, data.data(), static_cast<int>(data.size()));
  if (status == NATS_OK) status = natsMsgHeader_Set(msg, kInstanceHeader, instance_.c_str());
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
    if (!closed_cv_.wait_for(closed, kCallbacksDone, [&] {
          return closed_ && subscriptions_completed_ == subscriptions_.size();
        })) {
      log(LogLevel::warn, "nats_close_slow", {{"instance", instance_}, {"waited_ms", kCallbacksDone.count()}});
    }
  }
  for (auto& subscription : subscriptions_) {
    if (subscription->sub) natsSubscription_Destroy(subscription->sub);
    subscription->sub = nullptr;
  }
  natsConnection_Destroy(connection_);
  connection_ = nullptr;
  log(LogLevel::info, "nats_closed", {{"instance", instance_}, {"published", stats_.published.load()},
                                      {"received", stats_.received.load()}, {"dropped", stats_.dropped.load()}});
}

}  // namespace rams::server
