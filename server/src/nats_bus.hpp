// The server's connection to a NATS cluster (libnats): one connection over the --nats URLs that reconnects by
// itself, publishes and subscribes, on core NATS (fire and forget) or on one JetStream stream (durable: stored,
// replicated, and delivered to a subscriber that was away for a moment). libnats runs its callbacks on its own
// threads; a received message goes to the Asio side through one bounded queue (full: dropped and counted), and
// its handler runs on a strand of the server's io_context. Every message carries the sending instance's id in a
// header, and an instance never sees its own. Knows nothing of what the subjects mean (cluster_link.hpp does).
#pragma once
#include <boost/asio.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

struct __natsConnection;
struct __natsSubscription;
struct __natsOptions;
struct __jsCtx;
struct __natsMsg;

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
  std::atomic<uint64_t> durable_ready{0};   // 1 once the JetStream stream and its subscriptions are set up
  std::atomic<uint64_t> durable_published{0};  // messages handed to JetStream (publishDurable)
  std::atomic<uint64_t> durable_failed{0};  // of those, refused at once or not stored by the stream in time
};

// The one JetStream stream of the bus (NatsBus::durableStream): what it keeps, and for how long.
struct DurableStream {
  std::string name;                     // e.g. RAMS_COMMANDS
  std::string subjects;                 // e.g. rams.commands.> (one wildcard subject)
  std::chrono::seconds max_age{3600};   // older messages are removed
  int64_t max_messages = 100'000;       // past that the oldest are removed
  int64_t max_bytes = 256ll << 20;      // likewise
  int replicas = 3;                     // copies in the cluster; 1 when the NATS server is not clustered
  std::chrono::seconds duplicate_window{120};  // a message id published twice within it is stored once
};

class NatsBus {
 public:
  using Headers = std::map<std::string, std::string>;
  struct Message {
    std::string subject;
    std::string data;
    std::string origin;  // the sending instance's id
    Headers headers;     // every header but the origin's (one value each)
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
  // JetStream: the wait for an API answer (stream, consumer), the retry period of a setup that failed, the
  // durable publishes in flight (past it publishDurable waits at most kDurableStall, then fails).
  static constexpr std::chrono::milliseconds kDurableApiWait{2000};
  static constexpr std::chrono::milliseconds kDurableRetry{1000};
  static constexpr int64_t kDurableInFlight = 256;
  static constexpr std::chrono::milliseconds kDurableStall{50};
  // A durable publish the stream did not confirm within kDurableAckWait, or refused for want of a leader (its
  // node lost: nats-server's election timeout is 4-9 s), is sent again every kDurableResend, at most
  // kDurableAttempts times in all (about 16 s of refusals); the stream stores it once.
  static constexpr std::chrono::milliseconds kDurableAckWait{1000};
  static constexpr std::chrono::milliseconds kDurableResend{250};
  static constexpr int kDurableAttempts = 64;
  // The heartbeat of a durable subscription's consumer: one missed, libnats makes the consumer again (its node
  // died), from the next message, and tries again at every further one missed.
  static constexpr std::chrono::milliseconds kDurableHeartbeat{1000};

  // urls: nats://host:port of the cluster's nodes; instance: this server's id in every message it sends.
  // Does not connect yet.
  NatsBus(net::io_context& io, std::vector<std::string> urls, std::string instance);
  ~NatsBus();
  NatsBus(const NatsBus&) = delete;
  NatsBus& operator=(const NatsBus&) = delete;

  // Subscribes before start (the subscriptions are made at connect and made again after every reconnect).
  void subscribe(const std::string& subject, Handler handler);
  // Before start: the JetStream stream this bus makes sure exists once connected (created, or updated to this
  // configuration), and subscriptions to subjects of it. A durable subscription gets, in order and exactly once,
  // every message stored since the stream was set up (also while its connection or its consumer's node was
  // away), through an ordered consumer of its own that libnats makes again after a gap.
  void durableStream(DurableStream stream);
  void subscribeDurable(const std::string& subject, Handler handler);
  // Connects; when no node answers, keeps trying in the background (the server starts anyway, single-node
  // until the cluster is reachable). Throws std::runtime_error naming the URLs on a bad configuration.
  void start();
  // Fire and forget. Returns false when libnats refused it (closed, or its reconnect buffer full).
  bool publish(const std::string& subject, const std::string& data, const Headers& headers = {});
  // Stored in the stream before it is delivered. message_id: the same id published twice within the stream's
  // duplicate window is stored once. Returns false when it could not be handed to JetStream (not set up yet,
  // not connected, too many in flight); a publish the stream refuses later is counted and logged.
  bool publishDurable(const std::string& subject, const std::string& data, const Headers& headers,
                      const std::string& message_id);
  bool durableReady() const { return stats_.durable_ready == 1; }
  // Drains the subscriptions and flushes what was published, then closes; waits at most timeout (0: closes at
  // once, without draining). Idempotent.
  void close(std::chrono::milliseconds timeout);

  const std::string& instance() const { return instance_; }
  const BusStats& stats() const { return stats_; }

 private:
  struct Subscription {
    NatsBus* bus = nullptr;
    std::string subject;
    Handler handler;
    bool durable = false;
    __natsSubscription* sub = nullptr;
  };

  friend struct NatsCallbacks;  // libnats' callbacks (nats_bus.cpp), on its threads
  void enqueue(Subscription& subscription, Message message);  // a libnats thread
  void drain();                                                // the strand
  void noteDropped(const char* event, const std::string& detail = "");  // logs at most every 10 s
  void scheduleDurableSetup(std::chrono::milliseconds after);  // any thread
  bool setUpDurable();                                         // setup_strand_: stream and durable subscriptions
  bool subscribeDurableNow(Subscription& subscription);        // setup_mutex_ held
  void resendDurable(struct __natsMsg* msg, int attempt);      // a libnats thread: again after kDurableResend
  // Hands the message to JetStream (libnats then owns it and nulls *msg); message_id null: none to set. Returns
  // libnats' natsStatus (an enum nats.h does not let this header name).
  int sendDurable(struct __natsMsg** msg, const char* message_id);

  net::strand<net::io_context::executor_type> strand_;
  const std::vector<std::string> urls_;
  const std::string instance_;
  BusStats stats_;
  std::vector<std::unique_ptr<Subscription>> subscriptions_;
  __natsOptions* options_ = nullptr;
  std::mutex connection_mutex_;  // publish() against close()
  __natsConnection* connection_ = nullptr;

  std::optional<DurableStream> stream_;
  uint64_t first_seq_ = 0;  // durable subscriptions deliver from this stream sequence on (set up: the next one)
  net::strand<net::io_context::executor_type> setup_strand_;  // JetStream's blocking API calls, away from strand_
  net::steady_timer setup_timer_;
  std::mutex setup_mutex_;  // setUpDurable() against close()
  __jsCtx* js_ = nullptr;   // set once setup begins; publishDurable reads it only when durable_ready

  std::mutex queue_mutex_;
  std::deque<std::pair<Subscription*, Message>> queue_;

  std::mutex drop_log_mutex_;
  std::chrono::steady_clock::time_point last_drop_log_{};
  uint64_t drops_since_log_ = 0;

  std::mutex closed_mutex_;
  std::condition_variable closed_cv_;
  bool closed_ = false;                 // libnats ran the closed callback: no more connection callbacks
  size_t subscriptions_completed_ = 0;  // subscriptions whose last message callback has returned
  size_t subscriptions_made_ = 0;       // of those made, under setup_mutex_ or in start()
  std::atomic<bool> closing_{false};
};

}  // namespace rams::server
