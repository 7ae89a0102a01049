#include "rams/server/server.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <latch>
#include <memory>
#include <thread>

#include "cluster_link.hpp"
#include "hub.hpp"
#include "limits.hpp"
#include "rams/host/heap.hpp"
#include "rams/server/log.hpp"
#include "storage.hpp"
#include "sessions.hpp"
#include "tls.hpp"

namespace rams::server {

namespace {
// Creates the data directory and brings the schema up to date before any other connection opens.
std::string prepareDatabase(const ServerConfig& config) {
  std::filesystem::create_directories(config.data_dir);
  const std::string path = config.databasePath();
  if (isPostgresLocation(path)) {
    migrateStore(path);
    return path;
  }
  // Files made before new databases were created 0600: close them to group and others too.
  for (const std::string& file : {path, path + "-wal", path + "-shm"}) {
    namespace fs = std::filesystem;
    std::error_code error;
    const auto mode = fs::status(file, error).permissions();
    if (error || (mode & (fs::perms::group_all | fs::perms::others_all)) == fs::perms::none) continue;
    fs::permissions(file, fs::perms::owner_read | fs::perms::owner_write, fs::perm_options::replace, error);
    log(LogLevel::warn, "database_mode_fixed", {{"file", file}, {"mode", "0600"}, {"ok", !error}});
  }
  migrateStore(path);
  return path;
}
}  // namespace

ReaderPool::ReaderPool(const std::string& location, size_t count, std::chrono::milliseconds wait,
                       std::chrono::milliseconds query_timeout)
    : wait_(wait), query_timeout_(query_timeout) {
  for (size_t i = 0; i < count; ++i) {
    idle_.push_back(openStore(location, Store::Mode::reader));
  }
}

ReaderPool::Lease::~Lease() {
  if (!db_) return;
  db_->setDeadline(std::nullopt);
  {
    std::lock_guard lock(pool_->mutex_);
    pool_->idle_.push_back(std::move(db_));
  }
  pool_->available_.notify_one();
}

ReaderPool::Lease ReaderPool::acquire() {
  std::unique_lock lock(mutex_);
  if (!available_.wait_for(lock, wait_, [&] { return !idle_.empty(); })) {
    throw WriterError("database busy: no reader connection free within --reader-wait-ms " + std::to_string(wait_.count()));
  }
  auto db = std::move(idle_.back());
  idle_.pop_back();
  db->setDeadline(std::chrono::steady_clock::now() + query_timeout_);
  return Lease(*this, std::move(db));
}

namespace {
// Before the database is opened: a bad certificate or key stops the start with an error naming the file.
std::shared_ptr<net::ssl::context> tlsFor(const ServerConfig& config) {
  checkTlsOptions(config);
  if (config.tls_cert_file.empty()) return nullptr;
  return makeTlsContext(config);
}
}  // namespace

// Readers: one per query thread; session readers: one per network thread plus one spare.
Context::Context(ServerConfig c)
    : config(std::move(c)),
      tls(tlsFor(config)),
      writer(prepareDatabase(config), config.writer_queue_jobs),
      readers(config.databasePath(), config.reader_threads, std::chrono::milliseconds(config.reader_wait_ms),
              std::chrono::milliseconds(config.query_timeout_ms)),
      session_readers(config.databasePath(), config.io_threads + 1, std::chrono::milliseconds(config.reader_wait_ms),
                      std::chrono::milliseconds(config.query_timeout_ms)),
      query_pool(config.reader_threads) {
  hub = std::make_unique<Hub>(*this);
  if (!config.nats_urls.empty()) cluster = std::make_unique<ClusterLink>(*this, *hub);
  lowerQueryThreadPriority();
}

// A viewer can keep every query thread busy building large answers (each bounded by --max-points and
// --max-response-bytes, but back to back). On a small machine those threads would then take the CPU from the
// writer and the network threads, and gateways would wait seconds for their acks. Queries therefore run at a
// lower priority (Linux nice is per thread): ingest and live data go first, a query waits.
void Context::lowerQueryThreadPriority() {
  // Shared: the tasks may still be leaving arrive_and_wait() when this function has returned.
  auto all_running = std::make_shared<std::latch>(static_cast<std::ptrdiff_t>(config.reader_threads));
  for (size_t i = 0; i < config.reader_threads; ++i) {
    net::post(query_pool, [all_running] {
      if (::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), kQueryThreadNice) != 0) {
        log(LogLevel::warn, "query_priority_unchanged", {{"reason", std::strerror(errno)}});
      }
      // Each task waits for all the others, so each runs on a thread of its own.
      all_running->arrive_and_wait();
    });
  }
  all_running->wait();
}

Context::~Context() {
  query_pool.join();
  writer.stop();
}

struct Server::Impl {
  explicit Impl(ServerConfig config) : context(std::move(config)), acceptor(context.io), retention(context.io), stale(context.io) {
    setLogLevel(context.config.log_level);
    setLogFormat(context.config.log_format);
    const auto address = net::ip::make_address(context.config.listen_address);
    const net::ip::tcp::endpoint endpoint(address, context.config.port);
    acceptor.open(endpoint.protocol());
    acceptor.set_option(net::socket_base::reuse_address(true));
    acceptor.bind(endpoint);
    acceptor.listen(net::socket_base::max_listen_connections);
    port = acceptor.local_endpoint().port();
  }

  void accept() {
    acceptor.async_accept(net::make_strand(context.io), [this](beast::error_code error, net::ip::tcp::socket socket) {
      if (error) {
        if (error == net::error::operation_aborted || !acceptor.is_open()) return;
        log(LogLevel::warn, "accept_failed", {{"reason", error.message()}});
      } else {
        beast::error_code ignored;
        const auto peer = socket.remote_endpoint(ignored);
        std::string address = ignored ? "?" : Admission::addressKey(peer.address());
        if (!context.admission.admit(address)) {
          socket.close(ignored);  // pending budget or the address's cap full (logged once a minute per address)
        } else {
          // Small messages (live data, acks) go out at once: with Nagle's algorithm a write behind an unacknowledged
          // one waits for that ACK, which the peer may delay by up to 40 ms (live p99 107 -> 50 ms in bench/server).
          socket.set_option(net::ip::tcp::no_delay(true), ignored);
          startConnection(context, std::move(socket),
                          ConnectionSlot(context.metrics, context.admission, std::move(address),
                                         std::chrono::seconds(context.config.handshake_timeout_s)));
        }
      }
      accept();
    });
  }

  void scheduleRetention() {
    if (context.config.retention_days == 0) return;
    retention.expires_after(std::chrono::seconds(5));
    retention.async_wait([this](beast::error_code error) {
      if (error) return;
      const int64_t cutoff = nowNs() - static_cast<int64_t>(context.config.retention_days) * 86'400'000'000'000;
      context.writer.tryPush({[cutoff](Store& db) {
                                const int64_t removed = db.applyRetention(cutoff);
                                if (removed > 0) log(LogLevel::info, "retention", {{"removed_rows", removed}, {"cutoff_ns", cutoff}});
                              },
                              nullptr});
      retention.expires_after(std::chrono::hours(1));
      retention.async_wait([this](beast::error_code e) {
        if (!e) scheduleRetention();
      });
    });
  }

  // Every second the writer looks for devices that went quiet (limits::checkStale): one alarm per silence.
  void scheduleStaleCheck() {
    if (context.config.stale_alarm_s == 0) return;
    stale.expires_after(std::chrono::seconds(1));
    stale.async_wait([this](beast::error_code error) {
      if (error) return;
      const int64_t now = nowNs();
      const int64_t after = static_cast<int64_t>(context.config.stale_alarm_s) * 1'000'000'000;
      context.writer.tryPush({[now, after](Store& db) { db.checkStale(now, after); }, nullptr});
      scheduleStaleCheck();
    });
  }

  Context context;
  net::ip::tcp::acceptor acceptor;
  net::steady_timer retention;
  net::steady_timer stale;
  uint16_t port = 0;
  std::vector<std::thread> threads;
  std::mutex stop_mutex;
  std::condition_variable stopped_cv;
  bool stopped = false;
  bool started = false;
};

namespace {
ServerConfig withDefaults(ServerConfig config) {
  if (config.data_dir.empty()) config.data_dir = defaultDataDir();
  if (config.web_root.empty()) config.web_root = defaultWebRoot();
  return config;
}
}  // namespace

// Process-wide, here rather than in main(): a Server is what its process is for, and the benchmarks that run one
// in-process then measure it as rams-server runs.
Server::Server(ServerConfig config) {
  if (!host::keepFreedHeap()) log(LogLevel::warn, "heap_settings_refused", {{"detail", "mallopt failed"}});
  impl_ = std::make_unique<Impl>(withDefaults(std::move(config)));
}

Server::~Server() { stop(); }

uint16_t Server::port() const { return impl_->port; }

void Server::start() {
  if (impl_->started) return;
  impl_->started = true;
  impl_->accept();
  impl_->scheduleRetention();
  impl_->scheduleStaleCheck();
  if (impl_->context.cluster) impl_->context.cluster->start();
  for (unsigned i = 0; i < impl_->context.config.io_threads; ++i) {
    impl_->threads.emplace_back([this] { impl_->context.io.run(); });
  }
  log(LogLevel::info, "server_started",
      {{"listen", impl_->context.config.listen_address}, {"port", impl_->port},
       {"database", locationForLog(impl_->context.config.databasePath())}, {"web_root", impl_->context.config.web_root},
       {"tls", impl_->context.tls.enabled() ? (impl_->context.config.tls_required ? "required" : "optional") : "off"},
       {"nats", impl_->context.cluster ? impl_->context.cluster->bus().instance() : "off"}});
}

std::string Server::reloadTls() {
  auto& context = impl_->context;
  if (!context.tls.enabled()) {
    log(LogLevel::warn, "tls_reload_ignored", {{"reason", "no --tls-cert configured: the server is plain only"}});
    return "no TLS certificate configured";
  }
  try {
    context.tls.replace(makeTlsContext(context.config));  // logs tls_ready with the new subject and expiry
  } catch (const std::exception& error) {
    ++context.metrics.tls_reload_failures;
    log(LogLevel::error, "tls_reload_failed", {{"reason", error.what()}, {"kept", "the certificate loaded before"}});
    return error.what();
  }
  ++context.metrics.tls_reloads;
  log(LogLevel::info, "tls_reloaded", {{"certificate", context.config.tls_cert_file}, {"applies_to", "new connections"}});
  return "";
}

void Server::stop() {
  {
    std::lock_guard lock(impl_->stop_mutex);
    if (impl_->stopped) return;
    impl_->stopped = true;
  }
  auto& context = impl_->context;
  context.stopping = true;
  if (impl_->started) {
    net::post(context.io, [this] {
      beast::error_code ignored;
      impl_->acceptor.close(ignored);
      impl_->retention.cancel();
      impl_->stale.cancel();
    });
    if (context.cluster) context.cluster->stop();  // first: no more presence of devices about to go down
    context.hub->closeAll();
    // Give the close handshakes a moment, then stop the loop whatever state the peers are in.
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    context.io.stop();
    for (auto& thread : impl_->threads) thread.join();
    impl_->threads.clear();
  }
  context.query_pool.join();
  context.writer.stop();
  log(LogLevel::info, "server_stopped", {{"rows_committed", context.metrics.rows.load()}});
  {
    std::lock_guard lock(impl_->stop_mutex);
    impl_->stopped_cv.notify_all();
  }
}

void Server::wait() {
  std::unique_lock lock(impl_->stop_mutex);
  impl_->stopped_cv.wait(lock, [&] { return impl_->stopped; });
}

}  // namespace rams::server
