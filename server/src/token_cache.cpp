#include "token_cache.hpp"

#include <algorithm>

namespace rams::server {

std::optional<TokenInfo> TokenCache::find(Store& db, std::string_view token) {
  const std::string key = hashToken("", token);
  try {
    auto info = db.findToken(token);
    std::lock_guard lock(mutex_);
    if (!info) {
      entries_.erase(key);
      return info;
    }
    if (entries_.size() >= kCapacity && !entries_.count(key)) {
      entries_.erase(std::min_element(entries_.begin(), entries_.end(), [](const auto& a, const auto& b) {
        return a.second.confirmed < b.second.confirmed;
      }));
    }
    entries_[key] = Entry{*info, std::chrono::steady_clock::now()};
    return info;
  } catch (const std::exception& error) {
    if (!databaseUnreachable(error)) throw;
    std::lock_guard lock(mutex_);
    const auto found = entries_.find(key);
    if (found == entries_.end() || std::chrono::steady_clock::now() - found->second.confirmed > kTrust) throw;
    ++fallbacks_;
    return found->second.info;
  }
}

uint64_t TokenCache::fallbacks() const {
  std::lock_guard lock(mutex_);
  return fallbacks_;
}

}  // namespace rams::server
