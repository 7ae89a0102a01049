#include "rams/gateway/options.hpp"

#include <unistd.h>

#include <fstream>

#include "rams/host/options.hpp"
#include "rams/host/uplink_options.hpp"

namespace rams::gateway {

namespace {

using host::Error;
using host::Result;

constexpr const char* kUsage = R"(usage: rams-gateway [--config FILE] [--KEY=VALUE | --KEY VALUE]...

Relays RAMS devices (USB CDC serial, pseudo-terminal or TCP byte stream) to a RAMS server over WebSocket,
through a durable SQLite outbox: nothing the gateway has stored is lost or sent twice across link outages,
server restarts or a kill -9 of the gateway.

The config file holds the same keys as the flags, one KEY=VALUE per line ('#' starts a comment).
Flags override the file. Durations are in milliseconds.

)";
constexpr const char* kEpilogue = R"(
Signals: SIGINT/SIGTERM stop cleanly (outbox checkpointed, exit 0).
)";

constexpr std::int64_t kMaxMilliseconds = 86'400'000;

std::string hostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0 || name[0] == 0) return "rams-gateway";
  return name;
}

// The table of every key; `config` receives the values.
void describe(host::OptionTable& table, host::GatewayConfig& config) {
  using std::chrono::milliseconds;
  const auto nonEmpty = [](const std::string& value) -> Result<void> {
    if (value.empty()) return Error{"empty path"};
    return {};
  };
  table.configFile(host::ConfigFileFormat::key_value, "read KEY=VALUE lines from FILE (flags override them)")
      .text("gateway_id", "NAME", &config.uplink.gateway_id, "gateway name sent in gateway_hello (default: host name)",
            [](const std::string& value) -> Result<void> {
              if (value.empty() || value.size() > 128) return Error{"1..128 characters"};
              return {};
            })
      .text("token", "SECRET", &config.uplink.token, "per-gateway token sent in gateway_hello")
      .value("token_file", "FILE", "read the token from FILE (first line), keeps it out of the process list",
             [&config](const std::string& path) -> Result<void> {
               std::ifstream in(path);
               std::string line;
               if (!in || !std::getline(in, line)) return Error{"cannot read '" + path + "'"};
               config.uplink.token = host::trimBlanks(line);
               return {};
             })
      .itemList("server", "URL[,URL...]", &config.uplink.servers,
                "ws://HOST:PORT/PATH or wss://HOST:PORT/PATH; repeatable, or a comma-separated list: the servers "
                "are tried in that order, the next one (wrapping) at once after a failure, with backoff once every "
                "one failed; without it data only accumulates",
                [](const std::string& value) -> Result<void> {
                  if (!host::parseServerUrl(value))
                    return Error{"expected ws://HOST[:PORT][/PATH] or wss://HOST[:PORT][/PATH], got '" + value + "'"};
                  return {};
                })
      .text("ca_file", "FILE", &config.uplink.ca_file, "PEM CA certificates for wss:// (default: the system store)")
      .boolean("insecure", "true|false", &config.uplink.insecure,
               "wss:// without certificate verification (default false; logged as a warning)")
      .list("device", "PATH", &config.devices,
            "device to read, repeatable: /dev/ttyACM0, /dev/serial/by-id/..., a pty path, or tcp:HOST:PORT (QEMU "
            "-serial tcp:...,server=on). Missing devices are retried.")
      .number("baud", "N", &config.baud, 50u, 4'000'000u, "serial baud rate (default 115200; USB CDC and pty ignore it)")
      .text("outbox", "FILE", &config.outbox_path, "outbox database (default rams-gateway-outbox.sqlite)", nonEmpty)
      .number("outbox_max_bytes", "N", &config.outbox_max_bytes, std::uint64_t{1024},
              std::numeric_limits<std::uint64_t>::max(),
              "outbox size limit in bytes (default 1073741824 = 1 GiB); when full the oldest batches are dropped "
              "and the exact count is reported in an event")
      .number("outbox_reserve_bytes", "N", &config.outbox_reserve_bytes, std::uint64_t{0},
              std::numeric_limits<std::uint64_t>::max(),
              "free bytes kept on the outbox's file system (default 67108864 = 64 MiB): below it new measurements "
              "are dropped and counted like outbox-full drops (disk_low in /status), so uploading and "
              "acknowledging never need free space")
      .value("outbox_sync", "full|normal",
             "full: fsync every commit (survives power loss, default); normal: survives a crash of the gateway "
             "process but not of the machine",
             [&config](const std::string& value) -> Result<void> {
               if (value != "full" && value != "normal") return Error{"expected full or normal, got '" + value + "'"};
               config.outbox_sync_full = value == "full";
               return {};
             })
      .text("status_listen", "HOST:PORT", &config.status_listen,
            "serve GET /status (JSON) and /metrics (Prometheus) here, e.g. 127.0.0.1:8091",
            [](const std::string& value) -> Result<void> {
              if (!value.empty() && value.rfind(':') == std::string::npos)
                return Error{"expected HOST:PORT, got '" + value + "'"};
              return {};
            })
      .number("inflight_batches", "N", &config.uplink.inflight_batches, std::size_t{1}, std::size_t{4096},
              "unacknowledged batches in flight per device (default 64)")
      .number("max_batch_measurements", "N", &config.max_batch_measurements, std::size_t{1}, std::size_t{4096},
              "measurements per batch (default 1000, at most 4096)")
      .milliseconds("connect_timeout", &config.uplink.connect_timeout, 1, kMaxMilliseconds,
                    "TCP connect and TLS handshake (default 5000)")
      .milliseconds("handshake_timeout", &config.uplink.handshake_timeout, 1, kMaxMilliseconds,
                    "WebSocket handshake and welcome (default 5000)")
      .milliseconds("write_timeout", &config.uplink.write_timeout, 1, kMaxMilliseconds, "one WebSocket write (default 10000)")
      .milliseconds("idle_timeout", &config.uplink.idle_timeout, 1, kMaxMilliseconds,
                    "server silence before the link counts as dead; pings at half (default 20000)")
      .milliseconds("ack_timeout", &config.uplink.ack_timeout, 1, kMaxMilliseconds,
                    "oldest unacknowledged batch waits at most this before reconnecting (default 30000)")
      .milliseconds("reconnect_min", &config.uplink.reconnect_min, 1, kMaxMilliseconds,
                    "first reconnect delay (default 500); doubles per failure, with full jitter")
      .milliseconds("reconnect_max", &config.uplink.reconnect_max, 1, kMaxMilliseconds, "largest reconnect delay (default 30000)")
      .milliseconds("device_retry_min", &config.device_retry_min, 1, kMaxMilliseconds,
                    "first device reopen delay (default 200)")
      .milliseconds("device_retry_max", &config.device_retry_max, 1, kMaxMilliseconds,
                    "largest device reopen delay (default 5000)")
      .milliseconds("command_timeout", &config.command_timeout, 1, kMaxMilliseconds,
                    "device answer timeout for commands that carry none (default 10000)")
      .milliseconds("status_interval", &config.status_interval, 1, kMaxMilliseconds,
                    "period of device_status reports to the server (default 5000)")
      .logging(host::LogFormat::text);
}

}  // namespace

Result<ParsedOptions> parseOptions(int argc, const char* const* argv) {
  ParsedOptions parsed;
  host::OptionTable table(kUsage, kEpilogue);
  describe(table, parsed.config);
  auto help = table.parse(argc, argv);
  if (!help) return Error{help.error()};
  parsed.help = *help;
  if (parsed.help) return parsed;
  table.applyLogging();
  auto& config = parsed.config;
  if (config.uplink.gateway_id.empty()) config.uplink.gateway_id = hostName();
  if (!config.uplink.servers.empty() && config.uplink.token.empty())
    return Error{"option '--token': required when --server is set (or --token_file)"};
  return parsed;
}

std::string optionHelp() {
  host::GatewayConfig unused;
  host::OptionTable table(kUsage, kEpilogue);
  describe(table, unused);
  return table.help();
}

}  // namespace rams::gateway
