#include "rams/server/config.hpp"

#include "rams/host/options.hpp"

#include <cstdlib>
#include <filesystem>
#include <stdexcept>

namespace rams::server {

std::string defaultDataDir() {
  if (const char* dir = std::getenv("RAMS_DATA_DIR"); dir && *dir) return dir;
  if (const char* dir = std::getenv("XDG_DATA_HOME"); dir && *dir) return std::string(dir) + "/rams";
  return "data";
}

std::string defaultWebRoot() {
  std::error_code error;
  if (std::filesystem::is_directory("web/dist", error)) return "web/dist";
#ifdef RAMS_SERVER_SOURCE_DIR
  const std::string checkout = std::string(RAMS_SERVER_SOURCE_DIR) + "/web/dist";
  if (std::filesystem::is_directory(checkout, error)) return checkout;
#endif
  return "web/dist";
}

namespace {

constexpr const char* kUsage = R"(usage: rams-server [serve] [options]
       rams-server token add --role viewer|operator|admin|gateway [--name NAME] [--data-dir DIR | --db FILE]
       rams-server token list|revoke ID [--data-dir DIR | --db FILE]
       rams-server backup --to FILE [--data-dir DIR | --db FILE]
       rams-server migrate [--data-dir DIR | --db FILE]

Serves HTTP + WebSocket on one port: REST under /api/v1 (server/openapi.json), gateway ingest on /ws/gateway,
live data for browsers on /ws/live, /healthz, /metrics (Prometheus), the dashboard from --web-root.

options (also keys of a JSON config file given with --config FILE; flags override the file):
)";

// The table of every key; `c` receives the values. One table for the flags and the JSON config file's keys.
void describe(host::OptionTable& table, ServerConfig& c) {
  table.configFile(host::ConfigFileFormat::json, "read the keys from a JSON object in FILE (flags override them)")
      .text("listen", "ADDR", &c.listen_address,
          "bind address (default 0.0.0.0)")
      .number<uint16_t>("port", "N", &c.port, 0, 65535,
          "TCP port, 0 = any free port (default 8080)")
      .text("data-dir", "DIR", &c.data_dir,
          "database directory, holds rams.db (default $RAMS_DATA_DIR, else $XDG_DATA_HOME/rams, else "
          "./data)")
      .text("database", "PATH|URI", &c.database,
          "the store: a SQLite file (default rams.db in --data-dir), or a libpq connection URI "
          "postgresql://[user[:password]@]host[:port]/dbname[?param=value] for PostgreSQL (deploy/README.md)")
      .text("web-root", "DIR", &c.web_root,
          "static files of the dashboard (default: ./web/dist if present, else web/dist of the source "
          "checkout the server was built from)")
      .number<unsigned>("io-threads", "N", &c.io_threads, 1, 64,
          "network threads (default 2)")
      .number<unsigned>("reader-threads", "N", &c.reader_threads, 1, 64,
          "REST query threads, one SQLite connection each (default 2)")
      .number<unsigned>("reader-wait-ms", "MS", &c.reader_wait_ms, 10, 600'000,
          "a request waits this long for a free database reader, then 503 (default 2000)")
      .number<unsigned>("query-timeout-ms", "MS", &c.query_timeout_ms, 100, 3'600'000,
          "a query (or one CSV chunk) still running after this is interrupted, 503 (default 10000)")
      .number<size_t>("writer-queue", "N", &c.writer_queue_jobs, 1, 1'000'000,
          "jobs queued to the database writer; when full, gateways are not read (default 2048)")
      .number<size_t>("max-pending-connections", "N", &c.max_pending_connections, 1, 100'000,
          "connections not identified yet (TLS handshake, first request, gateway hello); more are closed "
          "at accept (default 64)")
      .number<size_t>("max-anonymous-connections", "N", &c.max_anonymous_connections, 1, 100'000,
          "connections whose requests carry no token (default 64)")
      .number<size_t>("max-operator-connections", "N", &c.max_operator_connections, 1, 100'000,
          "connections with a viewer/operator/admin token (default 128)")
      .number<size_t>("max-gateway-connections", "N", &c.max_gateway_connections, 1, 100'000,
          "gateway sessions after gateway_hello (default 64)")
      .number<size_t>("max-connections-per-address", "N", &c.max_connections_per_address, 1, 100'000,
          "pending + anonymous connections from one IP address (default 32)")
      .number<unsigned>("handshake-timeout", "S", &c.handshake_timeout_s, 1, 600,
          "a new connection is closed unless identified within S seconds of accept: TLS handshake, its "
          "first request whole, a gateway's hello (default 5)")
      .number<size_t>("max-body-bytes", "N", &c.max_body_bytes, 1024, 64 << 20,
          "HTTP body limit (default 65536)")
      .number<size_t>("max-message-bytes", "N", &c.max_message_bytes, 1024, 64 << 20,
          "WebSocket message limit (default 1048576)")
      .number<unsigned>("idle-timeout", "S", &c.idle_timeout_s, 1, 86400,
          "HTTP keep-alive: wait for the next request's first byte, seconds (default 60); a request must "
          "then arrive whole within --handshake-timeout")
      .number<size_t>("max-subscriptions", "N", &c.max_subscriptions, 1, 1'000'000,
          "device names one /ws/live connection may subscribe to, \"*\" counting as one; a subscribe over it "
          "is refused whole (default 1024)")
      .number<size_t>("max-subscribed-names", "N", &c.max_subscribed_names, 1, 100'000'000,
          "device names subscribed over all connections together (default 65536)")
      .number<size_t>("live-queue", "N", &c.live_queue_messages, 2, 100'000,
          "messages queued per browser; oldest live data dropped when full (default 256)")
      .number<size_t>("live-queue-bytes", "N", &c.live_queue_bytes, 1 << 20, size_t{1} << 34,
          "bytes queued per browser: live data over it is dropped, oldest first; a browser whose other "
          "messages alone exceed it is cut (default 8388608)")
      .number<size_t>("live-total-bytes", "N", &c.live_total_bytes, 1 << 20, size_t{1} << 36,
          "bytes queued to all browsers together; live data over it is dropped (default 100663296)")
      .number<unsigned>("live-stall-timeout", "S", &c.live_stall_timeout_s, 1, 3600,
          "a browser that has not taken a message for S seconds is cut, with a close reason (default 15)")
      .number<int64_t>("max-points", "N", &c.max_points, 4, 10'000'000,
          "cap of a history query's max_points per series; more is a 400 (default 20000)")
      .number<size_t>("max-response-bytes", "N", &c.max_response_bytes, 64 << 10, size_t{1} << 34,
          "a REST answer larger than this is refused with 400 too_large (default 16777216)")
      .number<double>("live-max-rate", "HZ", &c.live_max_rate_hz, kMinLiveRateHz, 10'000,
          "live samples per second per device to browsers: the default and the cap of a browser's "
          "subscribe.max_rate_hz (default 100)")
      .number<unsigned>("live-tick-ms", "MS", &c.live_tick_ms, 1, 1000,
          "live data goes to each browser at most once per MS, all its devices in one message (default 10)")
      .number<unsigned>("command-timeout", "MS", &c.command_timeout_ms, 100, 3'600'000,
          "default command timeout (default 30000)")
      .list("device", "PATH", &c.devices,
          "read a local device (serial port such as /dev/ttyACM0, pty, or tcp:HOST:PORT) in this process "
          "with the gateway's code, as gateway \"local\"; repeatable (config: a list)")
      .number<unsigned>("retention-days", "N", &c.retention_days, 0, 100'000,
          "delete measurements older than N days, hourly; 0 = keep (default 0)")
      .number<unsigned>("stale-alarm", "S", &c.stale_alarm_s, 0, 86'400,
          "a device without a new sample for S seconds raises a data_stale alarm; 0 = off (default 10)")
      .number<uint64_t>("max-seq-ahead", "N", &c.max_seq_ahead, 1, uint64_t{1} << 62,
          "refuse a batch whose seq is more than N past its device's last committed one, and close that "
          "gateway (default 1000000)")
      .number<uint64_t>("disk-reserve-bytes", "N", &c.disk_reserve_bytes, 0, uint64_t{1} << 62,
          "free bytes kept on the data directory's file system: below it new batches are refused with an "
          "error (the gateway keeps them and retries) (default 268435456)")
      .text("tls-cert", "FILE", &c.tls_cert_file,
          "PEM certificate chain (server certificate first): serve HTTPS and wss:// on the same port as "
          "plain HTTP/ws, told apart per connection by its first bytes (default: none)")
      .text("tls-key", "FILE", &c.tls_key_file,
          "PEM private key of --tls-cert (unencrypted). Both are checked at start: unreadable, mismatched "
          "or expired is an error naming the file. SIGHUP loads both again for new connections (after a "
          "renewal); a pair that fails those checks is refused and the one loaded before stays")
      .boolean("tls-required", "BOOL", &c.tls_required,
          "refuse plain (non-TLS) connections except from loopback, e.g. a local proxy or --device "
          "(default false)")
      .number<unsigned>("tls-handshake-timeout", "S", &c.tls_handshake_timeout_s, 1, 600,
          "TLS handshake deadline, seconds (default 10)")
      .boolean("allow-anonymous-view", "[BOOL]", &c.anonymous_viewer,
          "read-only access (REST GETs, /ws/live) without a token; never /metrics (default false; the old "
          "key anonymous-viewer is read too)", true)
      .itemList("nats", "URLS", &c.nats_urls,
          "NATS nodes shared with other rams-server instances (nats://host:port, comma-separated or repeated; "
          "config: a list): live data and device presence of every instance reach the browsers of each; "
          "default: none, a single server",
          [](const std::string& url) -> host::Result<void> {
            if (url.rfind("nats://", 0) == 0 || url.rfind("tls://", 0) == 0) return {};
            return host::Error{"'" + url + "' is not a NATS URL (nats://host:port or tls://host:port)"};
          })
      .list("allowed-origin", "ORIGIN", &c.allowed_origins,
          "a browser origin (https://host[:port]) besides the server's own that may open /ws/live; "
          "repeatable (config: a list)")
      .list("allowed-host", "NAME", &c.allowed_hosts,
          "a Host name requests may use when the server listens on a non-loopback address, besides IP "
          "literals and localhost (DNS rebinding); repeatable (config: a list)")
      .hidden("anonymous-viewer", [&c](const std::string& value) -> host::Result<void> {  // the old key
        auto parsed = host::parseBoolean(value);
        if (!parsed) return host::Error{parsed.error()};
        c.anonymous_viewer = *parsed;
        return {};
      })
      .logging(host::LogFormat::json);
}

}  // namespace

ServerConfig parseServeArguments(const std::vector<std::string>& args) {
  ServerConfig config;
  host::OptionTable table(kUsage, "", 27);
  describe(table, config);
  const auto parsed = table.parse(args);
  if (!parsed) throw std::invalid_argument(parsed.error());
  config.log_level = host::logLevelName(table.logLevel());
  config.log_format = table.logFormat();
  if (config.data_dir.empty()) config.data_dir = defaultDataDir();
  if (config.web_root.empty()) config.web_root = defaultWebRoot();
  checkTlsOptions(config);
  return config;
}

void checkTlsOptions(const ServerConfig& config) {
  if (config.tls_cert_file.empty() != config.tls_key_file.empty()) {
    throw std::invalid_argument("options tls-cert and tls-key go together: give both or neither");
  }
  if (config.tls_required && config.tls_cert_file.empty()) {
    throw std::invalid_argument("option tls-required needs tls-cert and tls-key");
  }
}

std::string serveHelp() {
  ServerConfig unused;
  host::OptionTable table(kUsage, "", 27);
  describe(table, unused);
  return table.help();
}

}  // namespace rams::server
