#pragma once
// What the uplink (uplink.hpp) is configured with, and the server URL form it accepts; part of GatewayConfig, written directly by rams-gateway's
// option table (gateway/src/options.cpp, whose --help documents every key).
#include <chrono>
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

namespace rams::host {

struct UplinkOptions {
  /// ws://HOST[:PORT][/PATH] or wss://HOST[:PORT][/PATH], tried in this order, wrapping (failover); empty = no uplink.
  std::vector<std::string> servers;
  std::string gateway_id;          ///< stable gateway name sent in gateway_hello (default: host name)
  std::string token;               ///< per-gateway secret sent in gateway_hello
  std::string software_version = "rams-gateway 0.1.0";
  std::string ca_file;             ///< PEM CA bundle for wss:// (empty: the system store)
  bool insecure = false;           ///< wss:// without certificate verification (logged loudly)
  std::size_t inflight_batches = 64;               ///< batches sent per device but not yet acknowledged, at most
  std::size_t max_control_messages = 1024;         ///< queued non-batch messages, at most (oldest dropped)
  std::chrono::milliseconds connect_timeout{5000};    ///< TCP connect (and TLS handshake) timeout
  std::chrono::milliseconds handshake_timeout{5000};  ///< WebSocket handshake + welcome timeout
  std::chrono::milliseconds write_timeout{10000};     ///< one WebSocket write, at most
  std::chrono::milliseconds idle_timeout{20000};      ///< server silence before the link is declared dead; pings at half
  std::chrono::milliseconds ack_timeout{30000};       ///< oldest unacknowledged batch waits at most this, then reconnect
  std::chrono::milliseconds reconnect_min{500};       ///< first reconnect delay (exponential backoff, full jitter)
  std::chrono::milliseconds reconnect_max{30000};     ///< largest reconnect delay
};

/// A server URL split into what the connection needs.
struct ServerAddress {
  bool tls = false;
  std::string host;
  std::string port;
  std::string target;
};
/// ws://HOST[:PORT][/PATH] or wss://HOST[:PORT][/PATH] (HOST may be [IPv6]); nullopt when it is not one.
std::optional<ServerAddress> parseServerUrl(const std::string& url);

}  // namespace rams::host
