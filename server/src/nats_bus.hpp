// The server's connection to a NATS cluster (libnats, core NATS): one connection over the --nats URLs that
// reconnects by itself, publishes, and subscribes. libnats runs its callbacks on its own threads; a received
// message goes to the Asio side through one bounded queue (full: dropped and counted), and its handler runs on a
// strand of the server's io_context. Every message carries the sending instance's id in a header, and an
// instance never sees its own. Knows nothing of what the subjects mean (cluster_link.hpp does).
#pragma once
#include <boost/asio.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

struct __natsConnection;
struct __natsSubscription;
struct __natsOptions;

namespace rams::server {

namespace net = boost::asio;

struct BusStats {
  std::atomic<uint64_t> connected{0};       // 1 while connected to a node of the cluster
  std::atomic<uint64_t> reconnects{0};      // connections lost and made again (to the same or another node)
  std::atomic<uint64_t> disconnects{0};     // connections lost
  std::atomic<uint64_t> published{0};       // messages handed to libnats
  std::atomic<uint64_t> publish_failed{0};  // publishes refused (closed, reconnect buffer full)
  std::atomic<uint64_t> received{0};        // messages of other instances handed to their handler
  std::atomic<uint64_t> refused{0};         // of those, refused by the handler (not a message it understands)
  std::atomic<uint64_t> dropped{0};         // received messages dropped: the queue to the io_context was full,
                                            // or libnats' own subscription buffer (slow consumer)
};

class NatsBus {
 public:
  struct Message {
    std::string subject;
    std::string data;
    std::string origin;  // the sending instance's id
  };
  // Returns "" when the message was taken, else why it was refused (counted, logged at most every 10 s).
  using Handler = std::function<std::string(const Message&)>;

  // Messages a reconnecting connection keeps for the cluster (bytes), received messages queued for the
  // io_context (count), and the waits of connect and flush (ms).
  static constexpr int kReconnectBufferBytes = 4 << 20;
  static constexpr size_t kQueueMessages = 8192;
  static constexpr std::chrono::milliseconds kReconnectWait{250};
  static constexpr std::chrono::milliseconds kConnectTimeout{2000};
  static constexpr std::chrono::milliseconds kCallbacksDone{2000};  // close(): wait for libnats' last callbacks

  // urls: nats://host:port of the cluster's nodes; instance: this server's id in every message it sends.
  // Does not connect yet.
  NatsBus(net::io_context& io, std::vector<std::string> urls, std::string instance);
  ~NatsBus();
  NatsBus(const NatsBus&) = delete;
  NatsBus& operator=(const NatsBus&) = delete;

  // Subscribes before start (the subscriptions are made at connect and made again after every reconnect).
  void subscribe(const std::string& subject, Handler handler);
  // Connects; when no node answers, keeps trying in the background (the server starts anyway, single-node
  // until the cluster is reachable). Throws std::runtime_error naming the URLs on a bad configuration.
  void start();
  // Fire and forget. Returns false when libnats refused it (closed, or its reconnect buffer full).
  bool publish(const std::string& subject, const std::string& data);
  // Drains the subscriptions and flushes what was published, then closes; waits at most timeout (0: closes at
  // once, without draining). Idempotent.
  void close(std::chrono::milliseconds timeout);

  const std::string& instance() const { return instance_; }
  const BusStats& stats() const { return stats_; }

 private:
  struct Subscription {
    NatsBus* bus;
    std::string subject;
    Handler handler;
    __natsSubscription* sub = nullptr;
  };

  friend struct NatsCallbacks;  // libnats' callbacks (nats_bus.cpp), on its threads
  void enqueue(Subscription& subscription, Message message);  // a libnats thread
  void drain();                                                // the strand
  void noteDropped(const char* event, const std::string& detail = "");  // logs at most every 10 s

  net::strand<net::io_context::executor_type> strand_;
  const std::vector<std::string> urls_;
  const std::string instance_;
  BusStats stats_;
  std::vector<std::unique_ptr<Subscription>> subscriptions_;
  __natsOptions* options_ = nullptr;
  std::mutex connection_mutex_;  // publish() against close()
  __natsConnection* connection_ = nullptr;

  std::mutex queue_mutex_;
  std::deque<std::pair<Subscription*, Message>> queue_;

  std::mutex drop_log_mutex_;
  std::chrono::steady_clock::time_point last_drop_log_{};
  uint64_t drops_since_log_ = 0;

  std::mutex closed_mutex_;
  std::condition_variable closed_cv_;
  bool closed_ = false;                 // libnats ran the closed callback: no more connection callbacks
  size_t subscriptions_completed_ = 0;  // subscriptions whose last message callback has returned
  std::atomic<bool> closing_{false};
};

}  // namespace rams::server
