#pragma once
// What the gateway loop (gateway.hpp) is configured with. rams-gateway fills it from its options
// (gateway/src/options.cpp, whose --help documents every key); rams-server --device fills it itself.
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

namespace rams::host {

struct GatewayConfig {
  std::string gateway_id;                 ///< stable gateway name sent in gateway_hello (default: host name)
  std::string token;                      ///< per-gateway secret sent in gateway_hello
  std::string server_url;                 ///< ws://host:port/path or wss://host:port/path; empty = no uplink
  std::string ca_file;                    ///< PEM CA bundle for wss:// (default: system store)
  bool insecure = false;                  ///< wss:// without certificate verification (logged loudly)
  std::vector<std::string> devices;       ///< serial device path, pty path, or tcp:HOST:PORT (repeatable)
  unsigned baud = 115200;                 ///< serial baud rate, bit/s (ignored by USB CDC and pty)
  std::string outbox_path = "rams-gateway-outbox.sqlite";  ///< outbox database file
  std::uint64_t outbox_max_bytes = 1ull << 30;             ///< outbox payload limit, bytes (default 1 GiB)
  /// Free bytes kept on the outbox's file system: below it measurements are dropped and counted instead of
  /// appended, so acknowledgements (deletes) and the drop reports always find room (default 64 MiB).
  std::uint64_t outbox_reserve_bytes = 64ull << 20;
  bool outbox_sync_full = true;           ///< fsync each commit (full) or only survive process death (normal)
  std::string status_listen;              ///< HOST:PORT of the HTTP /status and /metrics endpoint; empty = off
  std::size_t inflight_batches = 64;      ///< batches sent per device but not yet acknowledged, at most
  std::size_t max_batch_measurements = 1000;  ///< measurements per batch, at most
  std::chrono::milliseconds connect_timeout{5000};    ///< TCP connect (and TLS handshake) timeout
  std::chrono::milliseconds handshake_timeout{5000};  ///< WebSocket handshake + welcome timeout
  std::chrono::milliseconds write_timeout{10000};     ///< one WebSocket write, at most
  std::chrono::milliseconds idle_timeout{20000};      ///< silence from the server before the link is declared dead; pings at half
  std::chrono::milliseconds ack_timeout{30000};       ///< oldest unacknowledged batch waits at most this, then reconnect
  std::chrono::milliseconds reconnect_min{500};       ///< first reconnect delay (exponential backoff, full jitter)
  std::chrono::milliseconds reconnect_max{30000};     ///< largest reconnect delay
  std::chrono::milliseconds device_retry_min{200};    ///< first device reopen delay
  std::chrono::milliseconds device_retry_max{5000};   ///< largest device reopen delay
  std::chrono::milliseconds command_timeout{10000};   ///< device answer timeout when the command carries none
  std::chrono::milliseconds status_interval{5000};    ///< device_status report period
};

}  // namespace rams::host
