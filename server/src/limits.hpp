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

/// The limits stored for exactly this scope (test_id empty: the device's own), as JSON with updated_ns/_by.
std::optional<nlohmann::json> get(Database& db, const std::string& serial, std::optional<int64_t> test_id);
/// What applies: the test's override, else the device's own; {"limits": ..|null, "scope": "test"|"device"|null}.
nlohmann::json effective(Database& db, const std::string& serial, std::optional<int64_t> test_id);
/// Stores and audits (before and after); returns the stored limits.
nlohmann::json set(Database& db, const std::string& serial, std::optional<int64_t> test_id, const Limits& limits,
                   const std::string& who, int64_t now_ns);
/// Removes and audits; false when there were none.
bool remove(Database& db, const std::string& serial, std::optional<int64_t> test_id, const std::string& who,
            int64_t now_ns);

void audit(Database& db, const std::string& who, const std::string& action, const std::string& target,
           const nlohmann::json& before, const nlohmann::json& after, int64_t now_ns);
nlohmann::json auditList(Database& db, int64_t limit);

/// Sets acked_by/acked_ns of an event and audits it. nullopt: no such event; false: acknowledged before.
std::optional<bool> acknowledge(Database& db, int64_t event_id, const std::string& who, int64_t now_ns);

/// Writer side, after a batch is stored: samples with a valid angle beyond the effective limits open a
/// limit_excursion event (start, surface, limit); while it lasts its peak follows, and the first sample back
/// inside sets end_ns. Likewise the rate between consecutive valid samples above max_rate_radps opens a
/// rate_excursion (start, surface, limit_radps, peak_radps signed, end). A rising slip flag stores slip_suspected.
void observe(Database& db, const std::string& serial, const MeasurementColumns& columns);

/// Writer side, every second: a device whose newest batch arrived more than stale_ns ago (server clock) gets a
/// data_stale alarm (once per silence, detail {last_batch_ns: that arrival, end_ns: null}); its next batch sets
/// end_ns.
void checkStale(Database& db, int64_t now_ns, int64_t stale_ns);

}  // namespace rams::server::limits
