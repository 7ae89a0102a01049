#include "rams/server/config.hpp"

#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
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
template <class T>
T toNumber(const std::string& name, const std::string& text, T minimum, T maximum) {
  try {
    size_t used = 0;
    const long double value = std::stold(text, &used);
    if (used != text.size() || value < static_cast<long double>(minimum) ||
        value > static_cast<long double>(maximum)) {
      throw std::invalid_argument("");
    }
    return static_cast<T>(value);
  } catch (const std::exception&) {
    throw std::invalid_argument("option " + name + ": '" + text + "' is not a number in [" +
                                std::to_string(minimum) + ", " + std::to_string(maximum) + "]");
  }
}

bool toBool(const std::string& name, const std::string& text) {
  if (text == "true" || text == "1" || text == "yes") return true;
  if (text == "false" || text == "0" || text == "no") return false;
  throw std::invalid_argument("option " + name + ": '" + text + "' is not true/false");
}

// One table drives the config file keys and the flags, so they cannot drift apart.
void apply(ServerConfig& c, const std::string& key, const std::string& value) {
  if (key == "listen") c.listen_address = value;
  else if (key == "port") c.port = toNumber<uint16_t>(key, value, 0, 65535);
  else if (key == "data-dir") c.data_dir = value;
  else if (key == "web-root") c.web_root = value;
  else if (key == "io-threads") c.io_threads = toNumber<unsigned>(key, value, 1, 64);
  else if (key == "reader-threads") c.reader_threads = toNumber<unsigned>(key, value, 1, 64);
  else if (key == "reader-wait-ms") c.reader_wait_ms = toNumber<unsigned>(key, value, 10, 600'000);
  else if (key == "query-timeout-ms") c.query_timeout_ms = toNumber<unsigned>(key, value, 100, 3'600'000);
  else if (key == "writer-queue") c.writer_queue_jobs = toNumber<size_t>(key, value, 1, 1'000'000);
  else if (key == "max-pending-connections") c.max_pending_connections = toNumber<size_t>(key, value, 1, 100'000);
  else if (key == "max-anonymous-connections") c.max_anonymous_connections = toNumber<size_t>(key, value, 1, 100'000);
  else if (key == "max-operator-connections") c.max_operator_connections = toNumber<size_t>(key, value, 1, 100'000);
  else if (key == "max-gateway-connections") c.max_gateway_connections = toNumber<size_t>(key, value, 1, 100'000);
  else if (key == "max-connections-per-address") c.max_connections_per_address = toNumber<size_t>(key, value, 1, 100'000);
  else if (key == "handshake-timeout") c.handshake_timeout_s = toNumber<unsigned>(key, value, 1, 600);
  else if (key == "max-body-bytes") c.max_body_bytes = toNumber<size_t>(key, value, 1024, 64 << 20);
  else if (key == "max-message-bytes") c.max_message_bytes = toNumber<size_t>(key, value, 1024, 64 << 20);
  else if (key == "idle-timeout") c.idle_timeout_s = toNumber<unsigned>(key, value, 1, 86400);
  else if (key == "max-subscriptions") c.max_subscriptions = toNumber<size_t>(key, value, 1, 1'000'000);
  else if (key == "max-subscribed-names") c.max_subscribed_names = toNumber<size_t>(key, value, 1, 100'000'000);
  else if (key == "live-queue") c.live_queue_messages = toNumber<size_t>(key, value, 2, 100'000);
  else if (key == "live-queue-bytes") c.live_queue_bytes = toNumber<size_t>(key, value, 1 << 20, size_t{1} << 34);
  else if (key == "live-total-bytes") c.live_total_bytes = toNumber<size_t>(key, value, 1 << 20, size_t{1} << 36);
  else if (key == "live-stall-timeout") c.live_stall_timeout_s = toNumber<unsigned>(key, value, 1, 3600);
  else if (key == "max-points") c.max_points = toNumber<int64_t>(key, value, 4, 10'000'000);
  else if (key == "max-response-bytes") c.max_response_bytes = toNumber<size_t>(key, value, 64 << 10, size_t{1} << 34);
  else if (key == "live-max-rate") c.live_max_rate_hz = toNumber<double>(key, value, kMinLiveRateHz, 10'000);
  else if (key == "live-tick-ms") c.live_tick_ms = toNumber<unsigned>(key, value, 1, 1000);
  else if (key == "command-timeout") c.command_timeout_ms = toNumber<unsigned>(key, value, 100, 3'600'000);
  else if (key == "retention-days") c.retention_days = toNumber<unsigned>(key, value, 0, 100'000);
  else if (key == "stale-alarm") c.stale_alarm_s = toNumber<unsigned>(key, value, 0, 86'400);
  else if (key == "max-seq-ahead") c.max_seq_ahead = toNumber<uint64_t>(key, value, 1, uint64_t{1} << 62);
  else if (key == "disk-reserve-bytes") c.disk_reserve_bytes = toNumber<uint64_t>(key, value, 0, uint64_t{1} << 62);
  else if (key == "allow-anonymous-view" || key == "anonymous-viewer") c.anonymous_viewer = toBool(key, value);
  else if (key == "allowed-origin") c.allowed_origins.push_back(value);
  else if (key == "allowed-host") c.allowed_hosts.push_back(value);
  else if (key == "tls-cert") c.tls_cert_file = value;
  else if (key == "tls-key") c.tls_key_file = value;
  else if (key == "tls-required") c.tls_required = toBool(key, value);
  else if (key == "tls-handshake-timeout") c.tls_handshake_timeout_s = toNumber<unsigned>(key, value, 1, 600);
  else if (key == "device") {
    if (value.empty()) throw std::invalid_argument("option device: empty path");
    c.devices.push_back(value);
  }
  else if (key == "log-level") {
    if (value != "debug" && value != "info" && value != "warn" && value != "error") {
      throw std::invalid_argument("option log-level: '" + value + "' is not debug, info, warn or error");
    }
    c.log_level = value;
  } else {
    throw std::invalid_argument("unknown option '" + key + "' (see --help)");
  }
}

void applyFile(ServerConfig& c, const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument("config file " + path + " cannot be read");
  const auto doc = nlohmann::json::parse(in, nullptr, false);
  if (doc.is_discarded() || !doc.is_object()) {
    throw std::invalid_argument("config file " + path + " is not a JSON object");
  }
  for (const auto& [key, value] : doc.items()) {
    if ((key == "device" || key == "allowed-origin" || key == "allowed-host") && value.is_array()) {
      for (const auto& device : value) apply(c, key, device.is_string() ? device.get<std::string>() : device.dump());
      continue;
    }
    apply(c, key, value.is_string() ? value.get<std::string>() : value.dump());
  }
}
}  // namespace

ServerConfig parseServeArguments(const std::vector<std::string>& args) {
  ServerConfig config;
  for (size_t i = 0; i + 1 < args.size(); ++i) {
    if (args[i] == "--config") applyFile(config, args[i + 1]);
  }
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg.rfind("--", 0) != 0) throw std::invalid_argument("unexpected argument '" + arg + "' (see --help)");
    std::string key = arg.substr(2), value;
    if (const auto eq = key.find('='); eq != std::string::npos) {
      value = key.substr(eq + 1);
      key = key.substr(0, eq);
    } else if (key == "allow-anonymous-view" && (i + 1 >= args.size() || args[i + 1].starts_with("--"))) {
      value = "true";  // a switch: given alone it turns anonymous viewing on
    } else {
      if (i + 1 >= args.size()) throw std::invalid_argument("option --" + key + " needs a value");
      value = args[++i];
    }
    if (key != "config") apply(config, key, value);
  }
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
  return R"(usage: rams-server [serve] [options]
       rams-server token add --role viewer|operator|admin|gateway [--name NAME] [--data-dir DIR | --db FILE]
       rams-server token list|revoke ID [--data-dir DIR | --db FILE]
       rams-server backup --to FILE [--data-dir DIR | --db FILE]
       rams-server migrate [--data-dir DIR | --db FILE]

Serves HTTP + WebSocket on one port: REST under /api/v1 (server/openapi.json), gateway ingest on /ws/gateway,
live data for browsers on /ws/live, /healthz, /metrics (Prometheus), the dashboard from --web-root.

options (also keys of a JSON config file given with --config FILE; flags override the file):
  --listen ADDR            bind address (default 0.0.0.0)
  --port N                 TCP port, 0 = any free port (default 8080)
  --data-dir DIR           database directory, holds rams.db (default $RAMS_DATA_DIR, else $XDG_DATA_HOME/rams,
                           else ./data)
  --web-root DIR           static files of the dashboard (default: ./web/dist if present, else web/dist of
                           the source checkout the server was built from)
  --io-threads N           network threads (default 2)
  --reader-threads N       REST query threads, one SQLite connection each (default 2)
  --reader-wait-ms MS      a request waits this long for a free database reader, then 503 (default 2000)
  --query-timeout-ms MS    a query (or one CSV chunk) still running after this is interrupted, 503
                           (default 10000)
  --writer-queue N         jobs queued to the database writer; when full, gateways are not read (default 2048)
  --max-pending-connections N    connections not identified yet (TLS handshake, first request, gateway
                           hello); more are closed at accept (default 64)
  --max-anonymous-connections N  connections whose requests carry no token (default 64)
  --max-operator-connections N   connections with a viewer/operator/admin token (default 128)
  --max-gateway-connections N    gateway sessions after gateway_hello (default 64)
  --max-connections-per-address N  pending + anonymous connections from one IP address (default 32)
  --handshake-timeout S    a new connection is closed unless identified within S seconds of accept: TLS
                           handshake, its first request whole, a gateway's hello (default 5)
  --max-body-bytes N       HTTP body limit (default 65536)
  --max-message-bytes N    WebSocket message limit (default 1048576)
  --idle-timeout S         HTTP keep-alive: wait for the next request's first byte, seconds (default 60); a
                           request must then arrive whole within --handshake-timeout
  --max-subscriptions N    device names one /ws/live connection may subscribe to, "*" counting as one; a
                           subscribe over it is refused whole (default 1024)
  --max-subscribed-names N device names subscribed over all connections together (default 65536)
  --live-queue N           messages queued per browser; oldest live data dropped when full (default 256)
  --live-queue-bytes N     bytes queued per browser: live data over it is dropped, oldest first; a browser
                           whose other messages alone exceed it is cut (default 8388608)
  --live-total-bytes N     bytes queued to all browsers together; live data over it is dropped (default
                           100663296)
  --live-stall-timeout S   a browser that has not taken a message for S seconds is cut, with a close
                           reason (default 15)
  --max-points N           cap of a history query's max_points per series; more is a 400 (default 20000)
  --max-response-bytes N   a REST answer larger than this is refused with 400 too_large (default 16777216)
  --live-max-rate HZ       live samples per second per device to browsers: the default and the cap of a
                           browser's subscribe.max_rate_hz (default 100)
  --live-tick-ms MS        live data goes to each browser at most once per MS, all its devices in one message
                           (default 10)
  --command-timeout MS     default command timeout (default 30000)
  --device PATH            read a local device (serial port such as /dev/ttyACM0, pty, or tcp:HOST:PORT) in
                           this process with the gateway's code, as gateway "local"; repeatable (config: a list)
  --retention-days N       delete measurements older than N days, hourly; 0 = keep (default 0)
  --stale-alarm S          a device without a new sample for S seconds raises a data_stale alarm; 0 = off (default 10)
  --max-seq-ahead N        refuse a batch whose seq is more than N past its device's last committed one, and
                           close that gateway (default 1000000)
  --disk-reserve-bytes N   free bytes kept on the data directory's file system: below it new batches are
                           refused with an error (the gateway keeps them and retries) (default 268435456)
  --tls-cert FILE          PEM certificate chain (server certificate first): serve HTTPS and wss:// on the same
                           port as plain HTTP/ws, told apart per connection by its first bytes (default: none)
  --tls-key FILE           PEM private key of --tls-cert (unencrypted). Both are checked at start: unreadable,
                           mismatched or expired is an error naming the file. SIGHUP loads both again for
                           new connections (after a renewal); a pair that fails those checks is refused and
                           the one loaded before stays
  --tls-required BOOL      refuse plain (non-TLS) connections except from loopback, e.g. a local proxy or
                           --device (default false)
  --tls-handshake-timeout S  TLS handshake deadline, seconds (default 10)
  --allow-anonymous-view [BOOL]  read-only access (REST GETs, /ws/live) without a token; never /metrics
                           (default false; the old key anonymous-viewer is read too)
  --allowed-origin ORIGIN  a browser origin (https://host[:port]) besides the server's own that may open
                           /ws/live; repeatable (config: a list)
  --allowed-host NAME      a Host name requests may use when the server listens on a non-loopback address,
                           besides IP literals and localhost (DNS rebinding); repeatable (config: a list)
  --log-level LEVEL        debug, info, warn, error (default info)
  --help                   this text
)";
}

}  // namespace rams::server
