#include "admission.hpp"

#include "rams/server/log.hpp"

namespace rams::server {

namespace {
constexpr auto kRefusalLogInterval = std::chrono::minutes(1);
constexpr size_t kMaxRefusalLogEntries = 4096;
}  // namespace

const char* connectionClassName(ConnectionClass kind) {
  switch (kind) {
    case ConnectionClass::pending: return "pending";
    case ConnectionClass::anonymous: return "anonymous";
    case ConnectionClass::operator_: return "operator";
    case ConnectionClass::gateway: return "gateway";
  }
  return "?";
}

Admission::Admission(const ServerConfig& config)
    : limits_{config.max_pending_connections, config.max_anonymous_connections, config.max_operator_connections,
              config.max_gateway_connections},
      per_address_limit_(config.max_connections_per_address) {}

std::string Admission::addressKey(const boost::asio::ip::address& address) {
  if (address.is_v6() && address.to_v6().is_v4_mapped()) {
    return boost::asio::ip::make_address_v4(boost::asio::ip::v4_mapped, address.to_v6()).to_string();
  }
  return address.to_string();
}

uint64_t Admission::refusedTotal() const {
  uint64_t total = refused_per_address_.load();
  for (const auto& refused : refused_) total += refused.load();
  return total;
}

bool Admission::admit(const std::string& address) {
  std::lock_guard lock(mutex_);
  return reserve(address, ConnectionClass::pending, false);
}

bool Admission::move(const std::string& address, ConnectionClass from, ConnectionClass to) {
  if (from == to) return true;
  std::lock_guard lock(mutex_);
  // pending -> anonymous keeps the address's place; operator -> anonymous needs one.
  if (!reserve(address, to, countsPerAddress(from) && countsPerAddress(to))) return false;
  auto& from_count = counts_[static_cast<size_t>(from)];
  --from_count;
  if (countsPerAddress(from) && !countsPerAddress(to)) {
    const auto it = per_address_.find(address);
    if (it != per_address_.end() && --it->second == 0) per_address_.erase(it);
  }
  return true;
}

void Admission::release(const std::string& address, ConnectionClass kind) {
  std::lock_guard lock(mutex_);
  --counts_[static_cast<size_t>(kind)];
  if (countsPerAddress(kind)) {
    const auto it = per_address_.find(address);
    if (it != per_address_.end() && --it->second == 0) per_address_.erase(it);
  }
}

bool Admission::reserve(const std::string& address, ConnectionClass kind, bool address_counted_already) {
  const auto index = static_cast<size_t>(kind);
  if (counts_[index].load() >= limits_[index]) {
    ++refused_[index];
    refuse(address, std::string("max-") + connectionClassName(kind) + "-connections", limits_[index]);
    return false;
  }
  if (countsPerAddress(kind) && !address_counted_already) {
    auto& from_address = per_address_[address];
    if (from_address >= per_address_limit_) {
      ++refused_per_address_;
      refuse(address, "max-connections-per-address", per_address_limit_);
      return false;
    }
    ++from_address;
  }
  ++counts_[index];
  return true;
}

void Admission::refuse(const std::string& address, const std::string& budget, size_t limit) {
  const auto now = std::chrono::steady_clock::now();
  if (refusal_log_.size() >= kMaxRefusalLogEntries) {
    std::erase_if(refusal_log_, [&](const auto& entry) { return now - entry.second.logged >= kRefusalLogInterval; });
  }
  // Still full: a flood from that many addresses shares one entry rather than growing the map.
  const std::string key = refusal_log_.size() >= kMaxRefusalLogEntries && !refusal_log_.contains(address) ? "*" : address;
  auto [it, fresh] = refusal_log_.try_emplace(key);
  if (!fresh && now - it->second.logged < kRefusalLogInterval) {
    ++it->second.suppressed;
    return;
  }
  log(LogLevel::warn, "connection_refused",
      {{"peer", key}, {"budget", budget}, {"limit", limit},
       {"refused_since_last_log", it->second.suppressed}, {"next_log", "at most once a minute per address"}});
  it->second = {now, 0};
}

}  // namespace rams::server
