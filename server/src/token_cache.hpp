// Tokens the database confirmed, kept to answer while the database cannot be reached (PostgreSQL restarting or
// failing over), so that operators keep /metrics and /healthz and nothing is refused as "bad token" that is not.
// A token is taken from here only then, and only within kTrust of its last confirmation; otherwise the database
// decides, every time. Revoking writes to the database, so nothing can be revoked while it is away; a revoke made
// on another instance just before the outage holds again as soon as the database answers.
#pragma once
#include <chrono>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <unordered_map>

#include "storage.hpp"

namespace rams::server {

class TokenCache {
 public:
  static constexpr std::chrono::minutes kTrust{10};
  static constexpr size_t kCapacity = 4096;  // tokens remembered; the one confirmed longest ago goes first

  // The database's answer (remembered), or, when the database cannot be reached, the remembered one; with none
  // fresh enough, the store's error is thrown on.
  std::optional<TokenInfo> find(Store& db, std::string_view token);
  // Answers that came from memory because the database could not be reached.
  uint64_t fallbacks() const;

 private:
  struct Entry {
    TokenInfo info;
    std::chrono::steady_clock::time_point confirmed;
  };
  mutable std::mutex mutex_;
  std::unordered_map<std::string, Entry> entries_;  // by SHA-256 of the token (no token kept in memory)
  uint64_t fallbacks_ = 0;
};

}  // namespace rams::server
