// Travel and rate limits per surface (a device's own, or a test's override for one of its surfaces), the audit trail
// of who changed them or acknowledged an alarm, and the excursions beyond them found as batches are written.
// Angles in rad (SI) like every other REST field; the dashboard shows degrees. Part of the store (store_limits.cpp):
// its tables are read and written only here.
#pragma once
#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rams/server/sqlite.hpp"
#include "rams/server/store.hpp"

namespace rams::server::limits {

struct Limits {
  double min_rad = 0, max_rad = 0;
  double tolerance_rad = 0;   // the band inside each limit where the surface is "approaching" it
  double max_rate_radps = 0;  // highest allowed |d angle / dt|; 0: no rate limit
};

// A body that is not a valid set of limits; what() names the field.
struct Invalid : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// {"min_rad", "max_rad", "tolerance_rad", "max_rate_radps"}: finite, within +-pi, min < max,
/// 0 <= tolerance < (max - min) / 2; the rate (optional, 0 or absent: none) within [0, kMaxRateRadps].
inline constexpr double kMaxRateRadps = 100.0;
Limits parse(const nlohmann::json& body);

/// Limits as stored for one scope, with who set them last and when.
struct StoredLimits {
  Limits limits;
  int64_t updated_ns = 0;  // UTC ns
  std::string updated_by;  // the token's name
};
/// What applies to a surface: the test's override ("test"), else the device's own ("device"), or none (null).
struct EffectiveLimits {
  std::optional<StoredLimits> stored;
  const char* scope = nullptr;
};
/// One entry of the audit trail. before/after are the documents stored with it (document() of the limits, or
/// null), as they were then.
struct AuditRow {
  int64_t id = 0;
  int64_t t_ns = 0;
  std::string who, action, target;
  nlohmann::json before, after;
};

/// The one JSON form of a set of limits, for the REST answers and the audit trail's documents: min_rad, max_rad,
/// tolerance_rad, and max_rate_radps (null when there is no rate limit).
nlohmann::json document(const Limits& limits);

/// The limits stored for exactly this scope (test_id empty: the device's own).
template <class Db>
std::optional<StoredLimits> get(Db& db, const std::string& serial, std::optional<int64_t> test_id);
/// Stores and audits (before and after); returns the stored limits.
template <class Db>
StoredLimits set(Db& db, const std::string& serial, std::optional<int64_t> test_id, const Limits& limits,
                 const std::string& who, int64_t now_ns);
/// Removes and audits; false when there were none.
template <class Db>
bool remove(Db& db, const std::string& serial, std::optional<int64_t> test_id, const std::string& who,
            int64_t now_ns);

template <class Db>
void audit(Db& db, const std::string& who, const std::string& action, const std::string& target,
           const nlohmann::json& before, const nlohmann::json& after, int64_t now_ns);
/// The newest `limit` entries, newest first.
template <class Db>
std::vector<AuditRow> auditList(Db& db, int64_t limit);

/// Sets acked_by/acked_ns of an event and audits it. nullopt: no such event; false: acknowledged before.
template <class Db>
std::optional<bool> acknowledge(Db& db, int64_t event_id, const std::string& who, int64_t now_ns);

/// Writer side, after a batch is stored: samples with a valid angle beyond the effective limits open a
/// limit_excursion event (start, surface, limit); while it lasts its peak follows, and the first sample back
/// inside sets end_ns. Likewise the rate between consecutive valid samples above max_rate_radps opens a
/// rate_excursion (start, surface, limit_radps, peak_radps signed, end). A rising slip flag stores slip_suspected.
template <class Db>
void observe(Db& db, const std::string& serial, const MeasurementColumns& columns);

/// Writer side, every second: a device whose newest batch arrived more than stale_ns ago (server clock) gets a
/// data_stale alarm (once per silence, detail {last_batch_ns: that arrival, end_ns: null}); its next batch sets
/// end_ns.
template <class Db>
void checkStale(Db& db, int64_t now_ns, int64_t stale_ns);

}  // namespace rams::server::limits
