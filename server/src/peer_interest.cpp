#include "peer_interest.hpp"

#include <algorithm>

namespace rams::server {

namespace pj = rams::proto::json;

std::string PeerInterest::announced(const std::string& instance, std::string_view text, Clock::time_point now) {
  if (instance.empty() || instance.size() > kMaxInstanceIdLength) {
    return "interest.instance: the sender's id must be 1.." + std::to_string(kMaxInstanceIdLength) + " characters";
  }
  auto parsed = pj::parseInterest(text);
  if (const auto* error = std::get_if<pj::ParseError>(&parsed)) return error->message;
  auto& interest = std::get<pj::Interest>(parsed);
  std::lock_guard lock(mutex_);
  if (interest.empty()) {
    entries_.erase(instance);
    return "";
  }
  auto it = entries_.find(instance);
  if (it == entries_.end()) {
    eraseExpired(now);
    if (entries_.size() >= kMaxInstances) {
      return "interest.instance: " + std::to_string(kMaxInstances) +
             " other instances already announce what they watch (the bound of PeerInterest::kMaxInstances)";
    }
    it = entries_.emplace(instance, Entry{}).first;
  }
  it->second.interest = std::move(interest);
  it->second.expires = now + expiry_;
  return "";
}

bool PeerInterest::watched(const std::string& serial, Clock::time_point now) const {
  std::lock_guard lock(mutex_);
  return std::any_of(entries_.begin(), entries_.end(), [&](const auto& entry) {
    return entry.second.expires > now && entry.second.interest.wants(serial);
  });
}

size_t PeerInterest::expire(Clock::time_point now) {
  std::lock_guard lock(mutex_);
  return eraseExpired(now);
}

size_t PeerInterest::eraseExpired(Clock::time_point now) {
  return std::erase_if(entries_, [now](const auto& entry) { return entry.second.expires <= now; });
}

size_t PeerInterest::instances() const {
  std::lock_guard lock(mutex_);
  return entries_.size();
}

}  // namespace rams::server
