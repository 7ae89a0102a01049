// What the browsers of the other instances watch (rams.interest, cluster_link.hpp): each instance's latest
// announcement (interest.hpp), kept until it expires unrefreshed, so that a crashed instance's interest goes away.
// Bounded: at most kMaxInstances instances (each at most kMaxInterestNames names); a further instance is refused.
// Thread-safe: announcements arrive on the bus's strand, the questions come with every committed batch.
#pragma once
#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <string_view>

#include "rams/proto/json/interest.hpp"

namespace rams::server {

class PeerInterest {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr size_t kMaxInstances = 64;
  static constexpr size_t kMaxInstanceIdLength = 256;

  explicit PeerInterest(Clock::duration expiry) : expiry_(expiry) {}

  // The announcement text of an instance, received at now: "" when taken, else why it was refused (the
  // instance's earlier announcement then stays until it expires). An empty interest forgets the instance.
  std::string announced(const std::string& instance, std::string_view text, Clock::time_point now);
  // Some instance whose announcement has not expired at now watches the device (or every device).
  bool watched(const std::string& serial, Clock::time_point now) const;
  // Forgets the announcements expired at now; returns how many.
  size_t expire(Clock::time_point now);
  size_t instances() const;

 private:
  struct Entry {
    rams::proto::json::Interest interest;
    Clock::time_point expires;
  };
  const Clock::duration expiry_;
  size_t eraseExpired(Clock::time_point now);  // with mutex_ held

  mutable std::mutex mutex_;
  std::map<std::string, Entry, std::less<>> entries_;
};

}  // namespace rams::server
