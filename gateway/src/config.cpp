#include "rams/gateway/config.hpp"

#include <unistd.h>

#include <charconv>
#include <fstream>

namespace rams::gateway {

const char* const kOptionHelp = R"(usage: rams-gateway [--config FILE] [--KEY=VALUE | --KEY VALUE]...

Relays RAMS devices (USB CDC serial, pseudo-terminal or TCP byte stream) to a RAMS server over WebSocket,
through a durable SQLite outbox: nothing the gateway has stored is lost or sent twice across link outages,
server restarts or a kill -9 of the gateway.

The config file holds the same keys as the flags, one KEY=VALUE per line ('#' starts a comment).
Flags override the file. Durations are in milliseconds.

  --config FILE               read KEY=VALUE lines from FILE (where it appears among the flags)
  --gateway_id NAME           gateway name sent in gateway_hello (default: host name)
  --token SECRET              per-gateway token sent in gateway_hello
  --token_file FILE           read the token from FILE (first line), keeps it out of the process list
  --server URL                ws://HOST:PORT/PATH or wss://HOST:PORT/PATH; without it data only accumulates
  --ca_file FILE              PEM CA certificates for wss:// (default: the system store)
  --insecure true|false       wss:// without certificate verification (default false; logged as a warning)
  --device PATH               device to read, repeatable: /dev/ttyACM0, /dev/serial/by-id/..., a pty path,
                              or tcp:HOST:PORT (QEMU -serial tcp:...,server=on). Missing devices are retried.
  --baud N                    serial baud rate (default 115200; USB CDC and pty ignore it)
  --outbox FILE               outbox database (default rams-gateway-outbox.sqlite)
  --outbox_max_bytes N        outbox size limit in bytes (default 1073741824 = 1 GiB); when full the oldest
                              batches are dropped and the exact count is reported in an event
  --outbox_reserve_bytes N    free bytes kept on the outbox's file system (default 67108864 = 64 MiB): below
                              it new measurements are dropped and counted like outbox-full drops (disk_low in
                              /status), so uploading and acknowledging never need free space
  --outbox_sync full|normal   full: fsync every commit (survives power loss, default);
                              normal: survives a crash of the gateway process but not of the machine
  --status_listen HOST:PORT   serve GET /status (JSON) and /metrics (Prometheus) here, e.g. 127.0.0.1:8091
  --inflight_batches N        unacknowledged batches in flight per device (default 64)
  --max_batch_measurements N  measurements per batch (default 1000, at most 4096)
  --connect_timeout MS        TCP connect and TLS handshake (default 5000)
  --handshake_timeout MS      WebSocket handshake and welcome (default 5000)
  --write_timeout MS          one WebSocket write (default 10000)
  --idle_timeout MS           server silence before the link counts as dead; pings at half (default 20000)
  --ack_timeout MS            oldest unacknowledged batch waits at most this before reconnecting (default 30000)
  --reconnect_min MS          first reconnect delay (default 500); doubles per failure, with full jitter
  --reconnect_max MS          largest reconnect delay (default 30000)
  --device_retry_min MS       first device reopen delay (default 200)
  --device_retry_max MS       largest device reopen delay (default 5000)
  --command_timeout MS        device answer timeout for commands that carry none (default 10000)
  --status_interval MS        period of device_status reports to the server (default 5000)
  --help                      this text

Signals: SIGINT/SIGTERM stop cleanly (outbox checkpointed, exit 0).
)";

namespace {

template <class T>
bool parseNumber(const std::string& text, T& out) {
  const auto* end = text.data() + text.size();
  auto [ptr, ec] = std::from_chars(text.data(), end, out);
  return ec == std::errc() && ptr == end;
}

std::optional<std::string> parseDuration(const std::string& key, const std::string& value,
                                         std::chrono::milliseconds& out) {
  std::int64_t ms = 0;
  if (!parseNumber(value, ms) || ms <= 0 || ms > 86'400'000)
    return key + ": expected milliseconds in 1..86400000, got '" + value + "'";
  out = std::chrono::milliseconds(ms);
  return std::nullopt;
}

std::optional<std::string> parseBool(const std::string& key, const std::string& value, bool& out) {
  if (value == "true" || value == "1" || value == "yes") {
    out = true;
  } else if (value == "false" || value == "0" || value == "no") {
    out = false;
  } else {
    return key + ": expected true or false, got '" + value + "'";
  }
  return std::nullopt;
}

std::string trim(const std::string& text) {
  const auto first = text.find_first_not_of(" \t\r");
  if (first == std::string::npos) return {};
  return text.substr(first, text.find_last_not_of(" \t\r") - first + 1);
}

std::optional<std::string> readConfigFile(const std::string& path, GatewayConfig& config) {
  std::ifstream in(path);
  if (!in) return "config: cannot read '" + path + "'";
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (line.empty()) continue;
    const auto equals = line.find('=');
    if (equals == std::string::npos) return path + ":" + std::to_string(number) + ": expected KEY=VALUE";
    if (auto error = applyOption(trim(line.substr(0, equals)), trim(line.substr(equals + 1)), config))
      return path + ":" + std::to_string(number) + ": " + *error;
  }
  return std::nullopt;
}

std::string hostName() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0 || name[0] == 0) return "rams-gateway";
  return name;
}

}  // namespace

std::optional<std::string> applyOption(const std::string& key, const std::string& value, GatewayConfig& config) {
  auto count = [&](std::size_t& out, std::size_t lo, std::size_t hi) -> std::optional<std::string> {
    if (!parseNumber(value, out) || out < lo || out > hi)
      return key + ": expected an integer in " + std::to_string(lo) + ".." + std::to_string(hi) + ", got '" + value + "'";
    return std::nullopt;
  };
  if (key == "config") return readConfigFile(value, config);
  if (key == "gateway_id") {
    if (value.empty() || value.size() > 128) return std::string("gateway_id: 1..128 characters");
    config.gateway_id = value;
  } else if (key == "token") {
    config.token = value;
  } else if (key == "token_file") {
    std::ifstream in(value);
    std::string line;
    if (!in || !std::getline(in, line)) return "token_file: cannot read '" + value + "'";
    config.token = trim(line);
  } else if (key == "server") {
    if (!value.empty() && value.rfind("ws://", 0) != 0 && value.rfind("wss://", 0) != 0)
      return "server: expected ws://HOST:PORT/PATH or wss://HOST:PORT/PATH, got '" + value + "'";
    config.server_url = value;
  } else if (key == "ca_file") {
    config.ca_file = value;
  } else if (key == "insecure") {
    return parseBool(key, value, config.insecure);
  } else if (key == "device") {
    if (value.empty()) return std::string("device: empty path");
    config.devices.push_back(value);
  } else if (key == "baud") {
    std::size_t baud = 0;
    if (auto error = count(baud, 50, 4'000'000)) return error;
    config.baud = static_cast<unsigned>(baud);
  } else if (key == "outbox") {
    if (value.empty()) return std::string("outbox: empty path");
    config.outbox_path = value;
  } else if (key == "outbox_max_bytes") {
    if (!parseNumber(value, config.outbox_max_bytes) || config.outbox_max_bytes < 1024)
      return "outbox_max_bytes: expected an integer >= 1024, got '" + value + "'";
  } else if (key == "outbox_reserve_bytes") {
    if (!parseNumber(value, config.outbox_reserve_bytes))
      return "outbox_reserve_bytes: expected an integer >= 0, got '" + value + "'";
  } else if (key == "outbox_sync") {
    if (value != "full" && value != "normal") return "outbox_sync: expected full or normal, got '" + value + "'";
    config.outbox_sync_full = value == "full";
  } else if (key == "status_listen") {
    if (!value.empty() && value.rfind(':') == std::string::npos)
      return "status_listen: expected HOST:PORT, got '" + value + "'";
    config.status_listen = value;
  } else if (key == "inflight_batches") {
    return count(config.inflight_batches, 1, 4096);
  } else if (key == "max_batch_measurements") {
    return count(config.max_batch_measurements, 1, 4096);
  } else if (key == "connect_timeout") {
    return parseDuration(key, value, config.connect_timeout);
  } else if (key == "handshake_timeout") {
    return parseDuration(key, value, config.handshake_timeout);
  } else if (key == "write_timeout") {
    return parseDuration(key, value, config.write_timeout);
  } else if (key == "idle_timeout") {
    return parseDuration(key, value, config.idle_timeout);
  } else if (key == "ack_timeout") {
    return parseDuration(key, value, config.ack_timeout);
  } else if (key == "reconnect_min") {
    return parseDuration(key, value, config.reconnect_min);
  } else if (key == "reconnect_max") {
    return parseDuration(key, value, config.reconnect_max);
  } else if (key == "device_retry_min") {
    return parseDuration(key, value, config.device_retry_min);
  } else if (key == "device_retry_max") {
    return parseDuration(key, value, config.device_retry_max);
  } else if (key == "command_timeout") {
    return parseDuration(key, value, config.command_timeout);
  } else if (key == "status_interval") {
    return parseDuration(key, value, config.status_interval);
  } else {
    return "unknown option '" + key + "' (see --help)";
  }
  return std::nullopt;
}

std::optional<std::string> parseConfig(int argc, const char* const* argv, GatewayConfig& config, bool& help) {
  help = false;
  if (config.gateway_id.empty()) config.gateway_id = hostName();
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      help = true;
      return std::nullopt;
    }
    if (arg.rfind("--", 0) != 0) return "unexpected argument '" + arg + "' (options start with --; see --help)";
    arg.erase(0, 2);
    std::string key = arg, value;
    if (const auto equals = arg.find('='); equals != std::string::npos) {
      key = arg.substr(0, equals);
      value = arg.substr(equals + 1);
    } else if (i + 1 < argc) {
      value = argv[++i];
    } else {
      return "option --" + key + " needs a value";
    }
    if (auto error = applyOption(key, value, config)) return error;
  }
  if (config.server_url.rfind("wss://", 0) == 0 || config.server_url.rfind("ws://", 0) == 0) {
    if (config.token.empty()) return std::string("token: required when --server is set");
  }
  return std::nullopt;
}

}  // namespace rams::gateway
