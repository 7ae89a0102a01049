#include "rams/server/server.hpp"

#include <filesystem>
#include <thread>

#include "hub.hpp"
#include "limits.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "sessions.hpp"
#include "tls.hpp"

namespace rams::server {

namespace {
// Creates the data directory and brings the schema up to date before any other connection opens.
std::string prepareDatabase(const ServerConfig& config) {
  std::filesystem::create_directories(config.data_dir);
  const std::string path = config.databasePath();
  Database db(path, Database::Mode::read_write);
  configureConnection(db, true);
  migrate(db);
  return path;
}
}  // namespace

ReaderPool::ReaderPool(const std::string& path, size_t count) {
  for (size_t i = 0; i < count; ++i) {
    auto db = std::make_unique<Database>(path, Database::Mode::read_only);
    configureConnection(*db, false);
    idle_.push_back(std::move(db));
  }
}

ReaderPool::Lease::~Lease() {
  if (!db_) return;
  {
    std::lock_guard lock(pool_->mutex_);
    pool_->idle_.push_back(std::move(db_));
  }
  pool_->available_.notify_one();
}

ReaderPool::Lease ReaderPool::acquire() {
  std::unique_lock lock(mutex_);
  if (!available_.wait_for(lock, std::chrono::seconds(10), [&] { return !idle_.empty(); })) {
    throw WriterError("database busy: no reader connection free for 10 s");
  }
  auto db = std::move(idle_.back());
  idle_.pop_back();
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

// Readers: one per query thread, plus one per network thread (gateway token checks), plus one spare.
Context::Context(ServerConfig c)
    : config(std::move(c)),
      tls(tlsFor(config)),
      writer(prepareDatabase(config), config.writer_queue_jobs),
      readers(config.databasePath(), config.reader_threads + config.io_threads + 1),
      query_pool(config.reader_threads) {
  hub = std::make_unique<Hub>(*this);
}

Context::~Context() {
  query_pool.join();
  writer.stop();
}

struct Server::Impl {
  explicit Impl(ServerConfig config) : context(std::move(config)), acceptor(context.io), retention(context.io), stale(context.io) {
    setLogLevel(context.config.log_level);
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
      } else if (context.metrics.connections.load() >= context.config.max_connections) {
        ++context.metrics.connections_refused;
        beast::error_code ignored;
        socket.close(ignored);
      } else {
        // Small messages (live data, acks) go out at once: with Nagle's algorithm a write behind an unacknowledged
        // one waits for that ACK, which the peer may delay by up to 40 ms (live p99 107 -> 50 ms in bench/server).
        beast::error_code ignored;
        socket.set_option(net::ip::tcp::no_delay(true), ignored);
        startConnection(context, std::move(socket), ConnectionSlot(context.metrics));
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
      context.writer.tryPush({[cutoff](Database& db) {
                                const int64_t removed = store::applyRetention(db, cutoff);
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
      context.writer.tryPush({[now, after](Database& db) { limits::checkStale(db, now, after); }, nullptr});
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

Server::Server(ServerConfig config) : impl_(std::make_unique<Impl>(withDefaults(std::move(config)))) {}

Server::~Server() { stop(); }

uint16_t Server::port() const { return impl_->port; }

void Server::start() {
  if (impl_->started) return;
  impl_->started = true;
  impl_->accept();
  impl_->scheduleRetention();
  impl_->scheduleStaleCheck();
  for (unsigned i = 0; i < impl_->context.config.io_threads; ++i) {
    impl_->threads.emplace_back([this] { impl_->context.io.run(); });
  }
  log(LogLevel::info, "server_started",
      {{"listen", impl_->context.config.listen_address}, {"port", impl_->port},
       {"database", impl_->context.config.databasePath()}, {"web_root", impl_->context.config.web_root},
       {"tls", impl_->context.tls.enabled() ? (impl_->context.config.tls_required ? "required" : "optional") : "off"}});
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
