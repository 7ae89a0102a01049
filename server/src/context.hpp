// Shared state of one running server, visible to the sessions, the REST handlers and the hub.
#pragma once
#include <boost/asio.hpp>

#include <atomic>
#include <condition_variable>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "admission.hpp"
#include "rams/server/config.hpp"
#include "rams/server/writer.hpp"
#include "storage.hpp"
#include "storage_health.hpp"
#include "token_cache.hpp"

namespace boost::asio::ssl {
class context;
}

namespace rams::server {

namespace net = boost::asio;

class Hub;
class ClusterLink;

// Reader connections to the store (storage.hpp) for queries, one per concurrent reader; a Lease hands one out exclusively, for
// one request (or one chunk of a CSV export), never for as long as a client takes to read.
class ReaderPool {
 public:
  // wait: how long acquire() waits for a free connection; query_timeout: how long a lease's statements may run.
  ReaderPool(const std::string& location, size_t count, std::chrono::milliseconds wait, std::chrono::milliseconds query_timeout);
  class Lease {
   public:
    Lease(ReaderPool& pool, std::unique_ptr<Store> db) : pool_(&pool), db_(std::move(db)) {}
    Lease(Lease&&) = default;
    Lease& operator=(Lease&&) = default;
    ~Lease();
    Store& db() { return *db_; }

   private:
    ReaderPool* pool_;
    std::unique_ptr<Store> db_;
  };
  // Throws WriterError("database busy ...") when none is free within the wait; statements on the lease are
  // cancelled after the query timeout (queryTimedOut).
  Lease acquire();

 private:
  std::mutex mutex_;
  std::condition_variable available_;
  std::vector<std::unique_ptr<Store>> idle_;
  std::chrono::milliseconds wait_, query_timeout_;
};

struct Metrics {
  std::atomic<uint64_t> http_requests{0};
  std::atomic<uint64_t> http_errors_4xx{0};
  std::atomic<uint64_t> http_errors_5xx{0};
  std::atomic<uint64_t> connections{0};          // open TCP connections (all kinds)
  std::atomic<uint64_t> gateways{0};             // authenticated gateway connections
  std::atomic<uint64_t> browsers{0};             // live WebSocket connections
  std::atomic<uint64_t> batches{0};              // measurement batches committed
  std::atomic<uint64_t> rows{0};                 // measurement rows committed
  std::atomic<uint64_t> duplicate_batches{0};    // batches ignored as already received
  std::atomic<uint64_t> duplicate_rows{0};       // rows ignored: (device, t_ns) already stored
  std::atomic<uint64_t> seq_refused{0};          // batches refused: a seq before them missing, or too far ahead
  std::atomic<uint64_t> reserve_refused{0};      // batches refused: free disk space below the reserve
  std::atomic<uint64_t> backpressure_waits{0};   // times a gateway read paused because the writer queue was full
  std::atomic<uint64_t> protocol_errors{0};      // rejected WebSocket messages
  std::atomic<uint64_t> subscribe_refused{0};    // subscribes over --max-subscriptions or --max-subscribed-names
  std::atomic<uint64_t> auth_failures{0};
  std::atomic<uint64_t> device_claims_refused{0};  // messages for a device another gateway owns
  std::atomic<uint64_t> live_messages{0};        // messages queued to browsers
  std::atomic<uint64_t> live_dropped{0};         // live messages dropped for slow browsers
  std::atomic<uint64_t> live_cut{0};             // browsers closed: too slow, or over their byte budget
  std::atomic<uint64_t> live_queued_bytes{0};    // bytes waiting in every browser's send queue (a shared message counts per browser)
  std::atomic<uint64_t> commands{0};             // commands submitted
  std::atomic<uint64_t> commands_timed_out{0};
  std::atomic<uint64_t> commands_relayed{0};     // handed to the instance holding their device (cluster_link.hpp)
  std::atomic<uint64_t> tls_handshakes{0};          // TLS handshakes completed
  std::atomic<uint64_t> tls_handshake_failures{0};  // TLS handshakes that failed or timed out
  std::atomic<uint64_t> plain_refused{0};           // plain connections closed: tls_required and not loopback
  std::atomic<uint64_t> tls_reloads{0};             // certificate and key loaded again (SIGHUP)
  std::atomic<uint64_t> tls_reload_failures{0};     // reloads refused by the start checks: the old pair stays
};

// Rows committed per second, over the interval between two scrapes of /metrics at least a second apart (the
// rams_ingest_rows_per_second gauge): one per server, so that servers in one process do not share a rate.
class RowRate {
 public:
  // rows: the committed-rows counter now. Returns the rate of the last interval of at least one second.
  double sample(uint64_t rows) {
    std::lock_guard lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    if (!last_time_) last_time_ = now;  // the first scrape starts the first interval
    const double seconds = std::chrono::duration<double>(now - *last_time_).count();
    if (seconds >= 1.0) {
      rate_ = static_cast<double>(rows - last_rows_) / seconds;
      last_rows_ = rows;
      last_time_ = now;
    }
    return rate_;
  }

 private:
  std::mutex mutex_;
  uint64_t last_rows_ = 0;
  std::optional<std::chrono::steady_clock::time_point> last_time_;
  double rate_ = 0;
};

// The server's certificate and key as last loaded: at start, then on each reload (Server::reloadTls, SIGHUP).
// Each TLS connection takes the current pair when it is accepted and holds it for its whole life (ConnectionSlot),
// so a reload changes only new connections. A shared_ptr: its deleter is bound in tls.cpp, so only the TLS
// translation units include OpenSSL.
class TlsCertificate {
 public:
  explicit TlsCertificate(std::shared_ptr<net::ssl::context> loaded) : loaded_(std::move(loaded)) {}
  bool enabled() const { return current() != nullptr; }  // false: plain only, for the server's whole life
  std::shared_ptr<net::ssl::context> current() const {
    std::lock_guard lock(mutex_);
    return loaded_;
  }
  void replace(std::shared_ptr<net::ssl::context> loaded) {
    std::lock_guard lock(mutex_);
    loaded_ = std::move(loaded);
  }

 private:
  mutable std::mutex mutex_;
  std::shared_ptr<net::ssl::context> loaded_;
};

struct Context {
  ServerConfig config;
  TlsCertificate tls;
  net::io_context io{static_cast<int>(config.io_threads)};
  Writer writer;
  ReaderPool readers;          // REST handlers and CSV chunks, one per query thread
  ReaderPool session_readers;  // the network threads' lookups (token checks, a gateway's welcome): never wait for REST
  TokenCache tokens;           // every token check goes through it: answers while the database is away
  net::thread_pool query_pool;  // REST handlers and CSV export run here, never on the network threads
  Metrics metrics;
  RowRate row_rate;
  StorageHealth storage{config.data_dir};
  Admission admission{config};
  std::unique_ptr<Hub> hub;
  std::unique_ptr<ClusterLink> cluster;  // with --nats only: live data and presence of the other instances
  std::atomic<bool> stopping{false};

  explicit Context(ServerConfig c);
  ~Context();

 private:
  void lowerQueryThreadPriority();
};

}  // namespace rams::server
