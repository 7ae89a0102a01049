#pragma once
// What the gateway loop (gateway.hpp) is configured with. rams-gateway fills it from its options
// (gateway/src/options.cpp, whose --help documents every key); rams-server --device fills it itself.
// The uplink's settings are the uplink's own options (uplink.hpp), written there directly: a new uplink setting
// is added in one place.
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "rams/host/uplink_options.hpp"

namespace rams::host {

struct GatewayConfig {
  /// Server list, gateway id and token, TLS, in-flight window, timeouts and reconnect delays of the uplink;
  /// no server = no uplink (measurements only accumulate in the outbox).
  UplinkOptions uplink;
  std::vector<std::string> devices;       ///< serial device path, pty path, or tcp:HOST:PORT (repeatable)
  unsigned baud = 115200;                 ///< serial baud rate, bit/s (ignored by USB CDC and pty)
  std::string outbox_path = "rams-gateway-outbox.sqlite";  ///< outbox database file
  std::uint64_t outbox_max_bytes = 1ull << 30;             ///< outbox payload limit, bytes (default 1 GiB)
  /// Free bytes kept on the outbox's file system: below it measurements are dropped and counted instead of
  /// appended, so acknowledgements (deletes) and the drop reports always find room (default 64 MiB).
  std::uint64_t outbox_reserve_bytes = 64ull << 20;
  bool outbox_sync_full = true;           ///< fsync each commit (full) or only survive process death (normal)
  std::string status_listen;              ///< HOST:PORT of the HTTP /status and /metrics endpoint; empty = off
  std::size_t max_batch_measurements = 1000;  ///< measurements per batch, at most
  std::chrono::milliseconds device_retry_min{200};    ///< first device reopen delay
  std::chrono::milliseconds device_retry_max{5000};   ///< largest device reopen delay
  std::chrono::milliseconds command_timeout{10000};   ///< device answer timeout when the command carries none
  std::chrono::milliseconds status_interval{5000};    ///< device_status report period
};

}  // namespace rams::host
