// Everything an operator can set, from a JSON config file (--config) and/or command-line flags (flags win),
// read by the host options layer (rams/host/options.hpp).
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "rams/host/log.hpp"

namespace rams::server {

// The slowest live rate a browser may ask for (subscribe.max_rate_hz, --live-max-rate), Hz.
inline constexpr double kMinLiveRateHz = 0.1;

struct ServerConfig {
  std::string listen_address = "0.0.0.0";  // address to bind; 127.0.0.1 to keep it local
  uint16_t port = 8080;                    // TCP port for HTTP and WebSocket; 0 = any free port (tests)
  // Directory holding rams.db (+ WAL). Default: $RAMS_DATA_DIR, else $XDG_DATA_HOME/rams, else ./data.
  std::string data_dir;
  // The store (storage.hpp): a SQLite file (empty: rams.db in data_dir) or a libpq URI postgresql://... for the
  // PostgreSQL backend. The data directory is still where the disk reserve is measured and local outboxes live.
  std::string database;
  // Static files (the dashboard built by Vite); index.html served at /. Empty = defaultWebRoot().
  std::string web_root;
  unsigned io_threads = 2;                 // threads running the network event loop
  unsigned reader_threads = 2;             // threads (each with its own SQLite connection) for REST queries
  unsigned reader_wait_ms = 2000;          // a request waits this long for a free reader, then 503 database busy
  unsigned query_timeout_ms = 10'000;      // a reader's statements are interrupted after this (503), ms
  size_t writer_queue_jobs = 2048;         // bounded queue to the writer; full = stop reading from gateways
  // Connection budgets per class (admission.hpp). Pending: accepted, not identified yet (closed at accept when
  // full); anonymous: requests without a token; operator: with a viewer/operator/admin token; gateway: after
  // gateway_hello. A gateway is pending only for its handshake: browsers over budget never keep it out.
  size_t max_pending_connections = 64;
  size_t max_anonymous_connections = 64;
  size_t max_operator_connections = 128;
  size_t max_gateway_connections = 64;
  size_t max_connections_per_address = 32;  // pending + anonymous connections from one IP address
  // A new connection must be identified by then, counted from accept: TLS handshake, the first request whole,
  // a gateway's hello. One deadline for the whole stage, so a client trickling bytes cannot stretch it. Seconds.
  unsigned handshake_timeout_s = 5;
  size_t max_body_bytes = 64 * 1024;       // HTTP request body limit, bytes
  size_t max_message_bytes = 1 << 20;      // WebSocket message limit, bytes
  unsigned idle_timeout_s = 60;            // HTTP keep-alive idle timeout; WebSocket idle after keep-alive pings
  size_t max_subscriptions = 1024;         // device names one /ws/live connection may subscribe to ("*" is one)
  size_t max_subscribed_names = 65'536;    // device names subscribed over all connections together
  size_t live_queue_messages = 256;        // per browser connection; when full the oldest live data is dropped
  // Live queue memory in bytes: per browser and over all browsers. Live data over either is dropped, oldest
  // first; a browser whose status and command messages alone exceed its share, or that has not taken a
  // message for live_stall_timeout_s, is cut with a close reason.
  size_t live_queue_bytes = 8u << 20;
  size_t live_total_bytes = 96u << 20;
  unsigned live_stall_timeout_s = 15;
  int64_t max_points = 20'000;             // cap of a history query's max_points (per series)
  size_t max_response_bytes = 16u << 20;   // a REST answer larger than this is refused (400 too_large)
  double live_max_rate_hz = 100;           // default live sample rate per device sent to browsers, Hz (>= kMinLiveRateHz)
  // Live data goes to each browser at most once per tick, every subscribed device's new samples in one message
  // (the message rate does not grow with the device count); the wait adds at most this to the latency, ms.
  unsigned live_tick_ms = 10;
  unsigned command_timeout_ms = 30'000;    // default command timeout when a request gives none, ms
  unsigned retention_days = 0;             // measurements older than this are deleted hourly; 0 = keep forever
  unsigned stale_alarm_s = 10;             // a device without a new sample for this long raises data_stale; 0 = off
  // A batch seq more than this past its device's last committed one is refused and the gateway closed: an
  // honest gateway is never further ahead than its in-flight window (wire seqs are u63).
  uint64_t max_seq_ahead = 1'000'000;
  // Free bytes kept on the data directory's file system: below it new batches are refused (the gateway keeps
  // them and retries), so the database always has room to finish a commit and to checkpoint its WAL.
  uint64_t disk_reserve_bytes = 256ull << 20;
  // GET routes and /ws/live without a token (viewer role): off unless --allow-anonymous-view. Never /metrics.
  bool anonymous_viewer = false;
  // Browser origins besides the server's own (scheme://host[:port] as the browser sends it) that may open
  // /ws/live; a request whose Origin is neither is refused (403). No Origin (gateways, tools) is allowed.
  std::vector<std::string> allowed_origins;
  // Host names (besides IP literals and localhost) requests may name when the server listens on a
  // non-loopback address; any other Host is refused (400), which stops DNS rebinding. Empty: IPs and localhost.
  std::vector<std::string> allowed_hosts;
  std::string log_level = "info";          // debug, info, warn, error
  host::LogFormat log_format = host::LogFormat::json;  // --log-format: JSON lines unless text is asked for
  // Local devices read in this process (serial port, pty or tcp:HOST:PORT; --device, repeatable): see
  // local_devices.hpp. Empty = none.
  std::vector<std::string> devices;
  // TLS in the process (see tls.hpp). With a certificate and key, the one port serves both: each connection
  // whose first bytes are a TLS ClientHello gets HTTPS/wss, any other plain HTTP/ws. Both empty = plain only.
  std::string tls_cert_file;               // PEM certificate chain, server certificate first
  std::string tls_key_file;                // PEM private key of that certificate (unencrypted)
  bool tls_required = false;               // refuse plain connections, except from loopback (a local proxy, --device)
  unsigned tls_handshake_timeout_s = 10;   // a TLS handshake not finished by then is dropped, seconds
  // NATS nodes of the cluster shared with other instances (nats://host:port; --nats, a list): live data and
  // device presence go between the instances (cluster_link.hpp). Empty = a single server, no NATS needed.
  std::vector<std::string> nats_urls;
  // Tests only: false treats loopback peers like remote ones for tls_required (tests cannot connect from elsewhere).
  bool tls_plain_loopback_allowed = true;

  // The store's location as given to openStore(): --database, else rams.db in the data directory.
  std::string databasePath() const { return database.empty() ? data_dir + "/rams.db" : database; }
};

// Default data directory as documented on ServerConfig::data_dir.
std::string defaultDataDir();
// Default web root: web/dist under the current directory if it exists, else web/dist in the source checkout this
// server was built from if that exists, else "web/dist" (relative to the current directory).
std::string defaultWebRoot();

// Parses "serve" flags (and --config FILE first). Throws std::invalid_argument naming the bad option.
ServerConfig parseServeArguments(const std::vector<std::string>& args);
// tls-cert and tls-key both or neither; tls-required only with them. Throws std::invalid_argument.
void checkTlsOptions(const ServerConfig& config);
std::string serveHelp();

}  // namespace rams::server
