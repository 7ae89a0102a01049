// Admission control: every connection is in one class with a budget of its own, so that no kind of client can
// take the port away from the others.
//   pending    accepted, not identified yet: TLS handshake, first HTTP request, or a gateway's hello. All of it
//              within --handshake-timeout of accept (one deadline for the whole stage: a client that trickles
//              bytes cannot stretch it).
//   anonymous  its requests carry no token (static files, anonymous viewers).
//   operator   its requests carry a valid viewer/operator/admin token (REST, /ws/live).
//   gateway    a /ws/gateway session whose gateway_hello was accepted.
// Pending and anonymous connections also count against a per-address cap. A gateway is pending only for its
// handshake, so browsers filling their budgets never keep a gateway out. A refusal is logged once per address
// per minute (with the number of refusals in between) and counted per budget.
#pragma once
#include <boost/asio/ip/address.hpp>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <mutex>
#include <string>
#include <unordered_map>

#include "rams/server/config.hpp"

namespace rams::server {

enum class ConnectionClass { pending = 0, anonymous = 1, operator_ = 2, gateway = 3 };
inline constexpr size_t kConnectionClasses = 4;
const char* connectionClassName(ConnectionClass kind);

class Admission {
 public:
  explicit Admission(const ServerConfig& config);

  // The address a per-address cap counts (an IPv4-mapped IPv6 address is the IPv4 one).
  static std::string addressKey(const boost::asio::ip::address& address);

  // A new connection: a pending place, or false (logged and counted) when the pending budget or the address's
  // cap is full.
  bool admit(const std::string& address);
  // Moves a connection from one class to another; false (logged and counted, the connection keeps its class)
  // when the target budget or the address's cap is full.
  bool move(const std::string& address, ConnectionClass from, ConnectionClass to);
  void release(const std::string& address, ConnectionClass kind);

  size_t count(ConnectionClass kind) const { return counts_[static_cast<size_t>(kind)].load(); }
  size_t limit(ConnectionClass kind) const { return limits_[static_cast<size_t>(kind)]; }
  size_t perAddressLimit() const { return per_address_limit_; }
  uint64_t refused(ConnectionClass kind) const { return refused_[static_cast<size_t>(kind)].load(); }
  uint64_t refusedPerAddress() const { return refused_per_address_.load(); }
  uint64_t refusedTotal() const;

 private:
  static bool countsPerAddress(ConnectionClass kind) {
    return kind == ConnectionClass::pending || kind == ConnectionClass::anonymous;
  }
  // mutex_ held. False: full; logs and counts the refusal.
  bool reserve(const std::string& address, ConnectionClass kind, bool address_counted_already);
  void refuse(const std::string& address, const std::string& budget, size_t limit);  // mutex_ held

  std::array<size_t, kConnectionClasses> limits_;
  size_t per_address_limit_;
  mutable std::mutex mutex_;
  std::array<std::atomic<size_t>, kConnectionClasses> counts_{};
  std::array<std::atomic<uint64_t>, kConnectionClasses> refused_{};
  std::atomic<uint64_t> refused_per_address_{0};
  std::unordered_map<std::string, size_t> per_address_;  // pending + anonymous connections per address
  struct RefusalLog {
    std::chrono::steady_clock::time_point logged;
    uint64_t suppressed = 0;
  };
  // Bounded: entries older than a minute are dropped when it grows past kMaxRefusalLogEntries.
  std::unordered_map<std::string, RefusalLog> refusal_log_;
};

}  // namespace rams::server
