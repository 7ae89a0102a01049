// Server figures (bench/README.md), against an in-process rams-server on 127.0.0.1 with a temporary data directory:
//   ingest   sustained measurements/s through the gateway protocol (WebSocket, JSON batches, acks after commit);
//            --database postgresql://... --instances N: N servers on one PostgreSQL database
//   latency  gateway send -> browser receive, 64 devices x 100 Hz, 20 browsers (p50/p99); --nats: across instances
//   query    history of 1 h at 1 kHz downsampled to 2,000 points (p50/p95)
// Each mode prints one table row; --min-* bounds make it a pass/fail check (ctest smoke runs with loose bounds).
// Over 400 lines: the three modes share the in-process server, the clients and the table printing.
#include <pthread.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <boost/asio.hpp>
#include <boost/beast.hpp>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <mutex>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "cpu_report.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/server.hpp"
#include "rams/server/store.hpp"
#include "rams/server/writer.hpp"
#include "storage.hpp"

namespace net = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
namespace pj = rams::proto::json;
using namespace rams::server;
using Clock = std::chrono::steady_clock;

namespace {

struct Options {
  std::string mode = "all";
  double seconds = 10;
  int gateways = 4;
  int devices_per_gateway = 16;
  int batch = 500;       // samples per batch (ingest)
  int window = 8;        // unacknowledged batches per gateway connection
  double min_rate = 0;   // ingest: fail below this many rows/s
  double max_rss_growth_mib = 0;  // ingest: fail when RSS grows more than this from 20 % of the run to its end
  double max_p99_ms = 0; // latency: fail above
  double min_delivered = 0;  // latency: fail when browsers got less than this fraction of the device batches
  double max_p95_ms = 0; // query: fail above
  double query_minutes = 60;
  unsigned live_tick_ms = ServerConfig{}.live_tick_ms;  // latency: the server's --live-tick-ms
  // latency: NATS URLs (rams-server --nats): the gateways stream to one instance, the browsers read another.
  std::vector<std::string> nats_urls;
  // ingest: the store (rams-server --database; empty: SQLite in the temporary data directory) and the servers on
  // it, the gateways split evenly between them (two live instances need PostgreSQL: bench/failover/README.md).
  std::string database;
  int instances = 1;
  std::vector<long> nats_pids;  // ingest: the NATS nodes' processes, for the CPU report (--nats-pids)
};

long rssKb() {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stol(line.substr(6));
  }
  return 0;
}

double percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  const size_t index = std::min(values.size() - 1, static_cast<size_t>(p * static_cast<double>(values.size())));
  return values[index];
}

struct Fixture {
  std::filesystem::path dir;
  std::unique_ptr<Server> server;
  std::string location;  // the store: the SQLite file in dir, or the PostgreSQL URI given
  // A gateway token speaks for the gateway id it is named after: one per id, added while the server runs.
  std::string gatewayToken(const std::string& id) {
    const std::string token = newToken();
    openStore(location, Store::Mode::writer)->addToken(id, Role::gateway, token, nowNs());
    return token;
  }
  // instance: a name of its own for each server in the process (its data directory). database: a PostgreSQL URI
  // shared by the instances (each Server migrates it), or empty for SQLite in the data directory (seed: SQLite only).
  explicit Fixture(const std::function<void(Database&)>& seed = nullptr, unsigned live_tick_ms = ServerConfig{}.live_tick_ms,
                   const std::vector<std::string>& nats_urls = {}, const std::string& instance = "",
                   const std::string& database = "") {
    dir = std::filesystem::temp_directory_path() / ("rams-server-bench-" + std::to_string(::getpid()) + instance);
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir / "data");
    ServerConfig config;
    config.listen_address = "127.0.0.1";
    config.port = 0;
    config.data_dir = (dir / "data").string();
    config.web_root = (dir / "web").string();
    config.log_level = "warn";
    config.live_tick_ms = live_tick_ms;
    config.anonymous_viewer = true;  // the benchmark's browsers and queries read without a token
    config.nats_urls = nats_urls;
    config.database = database;
    location = config.databasePath();
    if (isPostgresLocation(location)) {
      if (seed) throw std::invalid_argument("the benchmark seeds SQLite only");  // the Server migrates it
    } else {
      Database db(location, Database::Mode::read_write);
      configureConnection(db, true);
      migrate(db);
      if (seed) seed(db);
    }
    server = std::make_unique<Server>(config);
    server->start();
  }
  ~Fixture() {
    server.reset();
    std::filesystem::remove_all(dir);
  }
  uint16_t port() const { return server->port(); }
};

using Ws = websocket::stream<beast::tcp_stream>;

// Names of the ingest load generator's threads (at most 15 characters: Linux thread names), for its CPU report.
constexpr const char* kSenderThread = "bench-gw-send";
constexpr const char* kAckThread = "bench-gw-acks";

std::unique_ptr<Ws> connect(net::io_context& io, uint16_t port, const std::string& target) {
  auto ws = std::make_unique<Ws>(io);
  beast::get_lowest_layer(*ws).connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), port));
  // Small messages sent as they come, as a browser and rams-gateway would want: with Nagle's algorithm a message
  // written while the previous one is unacknowledged waits for that ACK (delayed up to 40 ms on Linux).
  beast::get_lowest_layer(*ws).socket().set_option(net::ip::tcp::no_delay(true));
  ws->handshake("127.0.0.1", target);
  ws->text(true);
  return ws;
}

// Another thread is blocked in a read on this stream: a WebSocket close handshake would need that read, so the
// benchmark ends the TCP connection instead (the server treats it as a vanished gateway).
void closeUnderReader(Ws& ws) {
  beast::error_code ignored;
  beast::get_lowest_layer(ws).socket().shutdown(net::ip::tcp::socket::shutdown_both, ignored);
}

void hello(Ws& ws, const std::string& id, const std::string& token) {
  pj::GatewayHello message;
  message.gateway_id = id;
  message.token = token;
  ws.write(net::buffer(pj::serialize(message)));
  beast::flat_buffer buffer;
  ws.read(buffer);  // welcome
}

// ---- ingest ----
// The CPU report's group of one of this process's threads (cpu_report.hpp).
std::string threadGroup(const std::string& name) {
  if (name == kSenderThread || name == kAckThread) return "load generator (" + name + ")";
  return name == kWriterThreadName ? "server writer threads" : "server other threads";
}

bool runIngest(const Options& options) {
  if (options.instances < 1 || options.gateways % options.instances != 0) {
    throw std::invalid_argument("--gateways must be a multiple of --instances (the gateways are split evenly)");
  }
  if (options.instances > 1 && !isPostgresLocation(options.database)) {
    throw std::invalid_argument(
        "--instances above 1 needs --database postgresql://... (two live instances cannot share SQLite, "
        "bench/failover/README.md)");
  }
  std::vector<std::unique_ptr<Fixture>> servers;
  for (int i = 0; i < options.instances; ++i) {
    servers.push_back(std::make_unique<Fixture>(nullptr, ServerConfig{}.live_tick_ms, options.nats_urls,
                                                "-" + std::to_string(i), options.database));
  }
  rams::bench::ProcessGroups processes;
  if (isPostgresLocation(options.database)) {
    processes["PostgreSQL processes"] = rams::bench::postgresProcesses(options.database);
  }
  if (!options.nats_pids.empty()) processes["NATS nodes"] = options.nats_pids;
  std::atomic<bool> stop{false};
  std::atomic<uint64_t> acked_rows{0};
  std::atomic<int> connected{0};
  std::vector<std::thread> threads;
  const long rss_start = rssKb();
  std::vector<long> rss_samples;
  for (int g = 0; g < options.gateways; ++g) {
    threads.emplace_back([&, g] {
      ::pthread_setname_np(::pthread_self(), kSenderThread);
      Fixture& server = *servers[static_cast<size_t>(g % options.instances)];
      net::io_context io;
      auto ws = connect(io, server.port(), "/ws/gateway");
      hello(*ws, "bench-gw-" + std::to_string(g), server.gatewayToken("bench-gw-" + std::to_string(g)));
      ++connected;
      std::vector<uint64_t> seq(static_cast<size_t>(options.devices_per_gateway), 0);
      std::atomic<int> in_flight{0};
      std::thread reader([&] {
        ::pthread_setname_np(::pthread_self(), kAckThread);
        beast::flat_buffer buffer;
        beast::error_code error;
        while (!error) {
          buffer.clear();
          ws->read(buffer, error);
          if (error) break;
          --in_flight;
          acked_rows += static_cast<uint64_t>(options.batch);
        }
      });
      pj::MeasurementBatch batch;
      std::string text;
      int64_t t = 1'700'000'000'000'000'000;
      size_t device = 0;
      while (!stop) {
        if (in_flight.load() >= options.window) {
          std::this_thread::sleep_for(std::chrono::microseconds(200));
          continue;
        }
        batch.device = "bench-" + std::to_string(g) + "-" + std::to_string(device);
        batch.seq = ++seq[device];
        batch.samples.clear();
        for (int i = 0; i < options.batch; ++i) {
          batch.samples.push(t + static_cast<int64_t>(batch.seq) * 1'000'000'000 + i * 1'000'000, 0.001 * i, 1e-4,
                             i % 2, 1e-5, 0);
        }
        text.clear();
        pj::serializeTo(text, batch);
        ++in_flight;
        beast::error_code error;
        ws->write(net::buffer(text), error);
        if (error) break;
        device = (device + 1) % seq.size();
      }
      closeUnderReader(*ws);
      reader.join();
    });
  }
  // The run starts when every gateway is connected (its token added, its welcome read).
  while (connected < options.gateways) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const uint64_t rows_at_start = acked_rows.load();
  const auto cpu_start = rams::bench::cpuSnapshot(processes);
  const auto started = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - started).count() < options.seconds) {
    std::this_thread::sleep_for(std::chrono::milliseconds(std::min(1000, static_cast<int>(options.seconds * 1000))));
    rss_samples.push_back(rssKb());
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - started).count();
  const uint64_t rows = acked_rows.load() - rows_at_start;
  const auto cpu_end = rams::bench::cpuSnapshot(processes);
  stop = true;
  for (auto& thread : threads) thread.join();
  const double rate = static_cast<double>(rows) / elapsed;
  // Memory flatness: RSS in the last fifth of the run against the second fifth (after warm-up).
  const size_t n = rss_samples.size();
  const long early = n >= 5 ? rss_samples[n / 5] : rss_start;
  const long late = n ? rss_samples[n - 1] : rss_start;
  const double growth_mib = static_cast<double>(late - early) / 1024.0;
  const std::string store = isPostgresLocation(options.database) ? "PostgreSQL" : "SQLite";
  std::printf("| ingest | %d instance%s on %s, %d gateways x %d devices, %d samples/batch, window %d, %.0f s | %.0f measurements/s acked after commit | RSS %ld -> %ld -> %ld MiB (start, 20 %%, end); %s |\n",
              options.instances, options.instances == 1 ? "" : "s", store.c_str(), options.gateways,
              options.devices_per_gateway, options.batch, options.window, elapsed, rate, rss_start / 1024,
              early / 1024, late / 1024, rams::bench::cpuReport(cpu_start, cpu_end, elapsed, threadGroup).c_str());
  const bool rate_ok = options.min_rate <= 0 || rate >= options.min_rate;
  const bool rss_ok = options.max_rss_growth_mib <= 0 || growth_mib <= options.max_rss_growth_mib;
  if (!rate_ok) std::fprintf(stderr, "ingest: %.0f measurements/s is below --min-rate %.0f\n", rate, options.min_rate);
  if (!rss_ok) std::fprintf(stderr, "ingest: RSS grew %.1f MiB, more than --max-rss-growth-mib\n", growth_mib);
  return rate_ok && rss_ok;
}

// ---- latency ----
constexpr std::string_view kTimes = "\"t_ns\":[";
constexpr std::string_view kStatus = "\"status\":[";

// The integers of a JSON array whose first element starts at text[at].
std::vector<int64_t> integers(std::string_view text, size_t at) {
  std::vector<int64_t> values;
  const char* cursor = text.data() + at;
  const char* end = text.data() + text.size();
  while (cursor < end && *cursor != ']') {
    int64_t value = 0;
    const auto [next, status] = std::from_chars(cursor, end, value);
    if (status != std::errc()) break;
    values.push_back(value);
    cursor = next;
    if (cursor < end && *cursor == ',') ++cursor;
  }
  return values;
}

bool runLatency(const Options& options) {
  Fixture fixture(nullptr, options.live_tick_ms, options.nats_urls, "-a");
  // With --nats the browsers are on a second instance: the latency then includes the hop through NATS.
  std::unique_ptr<Fixture> reader;
  if (!options.nats_urls.empty()) reader = std::make_unique<Fixture>(nullptr, options.live_tick_ms, options.nats_urls, "-b");
  const uint16_t browser_port = reader ? reader->port() : fixture.port();
  const int devices = 64, browsers = 20;
  std::atomic<bool> stop{false};
  std::mutex mutex;
  std::vector<double> latencies_ms;
  std::vector<std::thread> threads;
  std::atomic<int> ready{0};
  uint64_t live_messages = 0;  // under mutex
  std::vector<double> wake_lateness_ms;  // under mutex
  for (int b = 0; b < browsers; ++b) {
    threads.emplace_back([&] {
      net::io_context io;
      auto ws = connect(io, browser_port, "/ws/live");
      pj::Subscribe subscribe;
      subscribe.devices = {"*"};
      ws->write(net::buffer(pj::serialize(subscribe)));
      ++ready;
      beast::get_lowest_layer(*ws).expires_never();
      beast::flat_buffer buffer;
      std::vector<double> local;
      uint64_t messages = 0;
      while (!stop) {
        buffer.clear();
        beast::error_code error;
        ws->read(buffer, error);
        if (error) break;
        const int64_t now = nowNs();
        const std::string_view text(static_cast<const char*>(buffer.cdata().data()), buffer.size());
        if (text.find("\"type\":\"live\"") == std::string_view::npos) continue;
        ++messages;
        // Scanned, not parsed, so that 20 "browsers" sharing the server's two cores cost little (real browsers
        // run elsewhere). Each entry has t_ns before status; status 1 marks the sample stamped at its batch's send.
        for (size_t at = text.find(kTimes); at != std::string_view::npos; at = text.find(kTimes, at)) {
          at += kTimes.size();
          const auto times = integers(text, at);
          const size_t status_at = text.find(kStatus, at);
          if (status_at == std::string_view::npos) break;
          const auto status = integers(text, status_at + kStatus.size());
          for (size_t i = 0; i < times.size() && i < status.size(); ++i) {
            if (status[i] == 1) local.push_back(static_cast<double>(now - times[i]) * 1e-6);
          }
        }
      }
      std::lock_guard lock(mutex);
      latencies_ms.insert(latencies_ms.end(), local.begin(), local.end());
      live_messages += messages;
    });
  }
  while (ready < browsers) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  std::this_thread::sleep_for(std::chrono::milliseconds(reader ? 1000 : 300));  // NATS: both connected
  // Four gateways with 16 devices each at 100 Hz; like rams-gateway (kBatchInterval 20 ms) each sends every 20 ms
  // one batch per device with its two new samples, the newer stamped at the send (status 1: the one measured).
  std::vector<std::thread> gateways;
  for (int g = 0; g < 4; ++g) {
    gateways.emplace_back([&, g] {
      net::io_context io;
      auto ws = connect(io, fixture.port(), "/ws/gateway");
      hello(*ws, "lat-gw-" + std::to_string(g), fixture.gatewayToken("lat-gw-" + std::to_string(g)));
      std::thread drain([&] {
        beast::flat_buffer buffer;
        beast::error_code error;
        while (!error) {
          buffer.clear();
          ws->read(buffer, error);
        }
      });
      uint64_t seq = 0;
      std::vector<double> lateness;  // how late this thread woke for its next send: the machine's scheduling delay
      auto next = Clock::now();
      std::string text;
      while (!stop) {
        ++seq;
        for (int d = 0; d < devices / 4; ++d) {
          pj::MeasurementBatch batch;
          batch.device = "lat-" + std::to_string(g) + "-" + std::to_string(d);
          batch.seq = seq;
          const int64_t sent_ns = nowNs();
          batch.samples.push(sent_ns - 10'000'000, 0.01 * static_cast<double>(seq % 100), 1e-4, false, 0, 0);
          batch.samples.push(sent_ns, 0.01 * static_cast<double>(seq % 100), 1e-4, false, 0, 1);
          text.clear();
          pj::serializeTo(text, batch);
          beast::error_code error;
          ws->write(net::buffer(text), error);
        }
        next += std::chrono::milliseconds(20);
        std::this_thread::sleep_until(next);
        lateness.push_back(std::chrono::duration<double, std::milli>(Clock::now() - next).count());
      }
      closeUnderReader(*ws);
      drain.join();
      std::lock_guard lock(mutex);
      wake_lateness_ms.insert(wake_lateness_ms.end(), lateness.begin(), lateness.end());
    });
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(options.seconds));
  stop = true;
  for (auto& thread : gateways) thread.join();
  fixture.server->stop();
  if (reader) reader->server->stop();  // closes the browsers
  for (auto& thread : threads) thread.join();
  const double p50 = percentile(latencies_ms, 0.50), p99 = percentile(latencies_ms, 0.99);
  const double expected = options.seconds * devices * 50.0 * browsers;  // device batches the browsers should see
  std::printf("| live latency%s | 64 devices x 100 Hz (20 ms batches), 4 gateways, 20 browsers, live tick %u ms, %.0f s | p50 %.2f ms, p99 %.2f ms | %zu of ~%.0f device batches received in %llu live messages; gateway threads woke late by p50 %.2f ms, p99 %.2f ms |\n",
              reader ? " across instances (gateways on A, browsers on B, NATS)" : "", options.live_tick_ms, options.seconds, p50, p99, latencies_ms.size(), expected,
              static_cast<unsigned long long>(live_messages), percentile(wake_lateness_ms, 0.5),
              percentile(wake_lateness_ms, 0.99));
  const double delivered = static_cast<double>(latencies_ms.size()) / expected;
  if (delivered < options.min_delivered) {
    std::fprintf(stderr, "latency: browsers got %.0f %% of the device batches, less than --min-delivered\n", 100 * delivered);
  }
  return !latencies_ms.empty() && (options.max_p99_ms <= 0 || p99 <= options.max_p99_ms) &&
         delivered >= options.min_delivered;
}

// ---- history query ----
bool runQuery(const Options& options) {
  const int64_t t0 = 1'700'000'000'000'000'000;
  const int64_t samples = static_cast<int64_t>(options.query_minutes * 60 * 1000);
  const auto seeding = Clock::now();
  Fixture fixture([&](Database& db) {
    std::mt19937 random(1);
    std::normal_distribution<double> step(0, 1e-4);
    double angle = 0;
    int64_t seq = 0;
    for (int64_t start = 0; start < samples; start += 10'000) {
      Transaction transaction(db);
      for (int64_t b = start; b < std::min(samples, start + 10'000); b += 1000) {
        MeasurementColumns columns;
        for (int64_t i = b; i < std::min(samples, b + 1000); ++i) {
          angle += step(random);
          columns.push(t0 + i * 1'000'000, angle, 1e-4, false, 0, 0);
        }
        store::writeBatch(db, "query-dev", ++seq, columns, t0);
      }
      transaction.commit();
    }
  });
  const double seed_s = std::chrono::duration<double>(Clock::now() - seeding).count();
  std::vector<double> times_ms;
  std::mt19937 random(2);
  size_t points = 0;
  const int64_t span = samples * 1'000'000;
  for (int i = 0; i < 60; ++i) {
    // Full range, then random zoom windows (at least 1 min) as a dashboard would ask for.
    int64_t from = t0, to = t0 + span - 1;
    if (i % 2 == 1) {
      std::uniform_int_distribution<int64_t> start(0, std::max<int64_t>(1, span - 60'000'000'000));
      from = t0 + start(random);
      to = std::min(t0 + span - 1, from + std::uniform_int_distribution<int64_t>(60'000'000'000, span)(random));
    }
    const std::string target = "/api/v1/devices/query-dev/measurements?from_ns=" + std::to_string(from) +
                               "&to_ns=" + std::to_string(to) + "&max_points=2000";
    net::io_context io;
    beast::tcp_stream stream(io);
    stream.connect(net::ip::tcp::endpoint(net::ip::make_address("127.0.0.1"), fixture.port()));
    http::request<http::empty_body> request{http::verb::get, target, 11};
    request.set(http::field::host, "127.0.0.1");
    const auto started = Clock::now();
    http::write(stream, request);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(64u << 20);
    http::read(stream, buffer, parser);
    times_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - started).count());
    if (i == 0) {
      auto body = nlohmann::json::parse(parser.get().body());
      points = body["series"][0]["count"].get<size_t>();
    }
  }
  const double p50 = percentile(times_ms, 0.5), p95 = percentile(times_ms, 0.95);
  std::printf("| history query | %.0f min at 1 kHz (%lld rows, seeded in %.0f s), max_points=2000 | p50 %.1f ms, p95 %.1f ms | %zu points for the full range |\n",
              options.query_minutes, static_cast<long long>(samples), seed_s, p50, p95, points);
  return points > 0 && points <= 2000 && (options.max_p95_ms <= 0 || p95 <= options.max_p95_ms);
}

int run(int argc, char** argv) {
  Options options;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (size_t i = 0; i < args.size(); ++i) {
    const auto& a = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
      return args[++i];
    };
    if (a == "--help") {
      std::cout << "usage: rams-server-bench [ingest|latency|query|all] [--seconds S] [--gateways N]\n"
                   "  [--devices-per-gateway N] [--batch N] [--window N] [--query-minutes M]\n"
                   "  [--min-rate ROWS_PER_S] [--max-rss-growth-mib MIB] [--max-p99-ms MS] [--max-p95-ms MS]\n"
                   "  [--live-tick-ms MS] [--min-delivered FRACTION] [--nats URL,URL,...]\n"
                   "  [--database postgresql://...] [--instances N] [--nats-pids PID,PID,...]\n"
                   "ingest: gateways stream measurement_batch messages over loopback WebSocket, counted when acked\n"
                   "  (after COMMIT); RSS is this whole process (server and clients). --database: the servers' store\n"
                   "  (default SQLite in a temporary directory); --instances N: N servers on that PostgreSQL database,\n"
                   "  the gateways split evenly between them. The notes say where the CPU went (this process's\n"
                   "  threads, the PostgreSQL cluster's processes, the --nats-pids, the whole machine).\n"
                   "latency: 64 devices x 100 Hz over 4 gateways, 20 browsers subscribed to '*'; latency is sample\n"
                   "  time (gateway send) to browser receive, for every device batch in each live message. --nats:\n"
                   "  two instances on that NATS cluster, the gateways on one and the browsers on the other.\n"
                   "query: history over --query-minutes of 1 kHz data, max_points=2000, 60 requests.\n";
      return 0;
    }
    if (a == "ingest" || a == "latency" || a == "query" || a == "all") options.mode = a;
    else if (a == "--seconds") options.seconds = std::stod(value());
    else if (a == "--gateways") options.gateways = std::stoi(value());
    else if (a == "--devices-per-gateway") options.devices_per_gateway = std::stoi(value());
    else if (a == "--batch") options.batch = std::stoi(value());
    else if (a == "--window") options.window = std::stoi(value());
    else if (a == "--database") options.database = value();
    else if (a == "--instances") options.instances = std::stoi(value());
    else if (a == "--nats-pids") {
      std::stringstream list(value());
      for (std::string pid; std::getline(list, pid, ',');) options.nats_pids.push_back(std::stol(pid));
    }
    else if (a == "--min-rate") options.min_rate = std::stod(value());
    else if (a == "--max-rss-growth-mib") options.max_rss_growth_mib = std::stod(value());
    else if (a == "--max-p99-ms") options.max_p99_ms = std::stod(value());
    else if (a == "--min-delivered") options.min_delivered = std::stod(value());
    else if (a == "--max-p95-ms") options.max_p95_ms = std::stod(value());
    else if (a == "--query-minutes") options.query_minutes = std::stod(value());
    else if (a == "--live-tick-ms") options.live_tick_ms = static_cast<unsigned>(std::stoul(value()));
    else if (a == "--nats") {
      std::stringstream list(value());
      for (std::string url; std::getline(list, url, ',');) options.nats_urls.push_back(url);
    }
    else {
      std::cerr << "unknown argument " << a << " (see --help)\n";
      return 2;
    }
  }
  setLogLevel("warn");
  bool ok = true;
  std::printf("| benchmark | setup | result | notes |\n|---|---|---|---|\n");
  if (options.mode == "ingest" || options.mode == "all") ok = runIngest(options) && ok;
  if (options.mode == "latency" || options.mode == "all") ok = runLatency(options) && ok;
  if (options.mode == "query" || options.mode == "all") ok = runQuery(options) && ok;
  std::fflush(stdout);
  if (!ok) std::fprintf(stderr, "rams-server-bench: a figure is outside its bound\n");
  return ok ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& error) {  // a bad argument, or a store or server that cannot start
    std::fprintf(stderr, "rams-server-bench: %s\n", error.what());
    return 2;
  }
}
