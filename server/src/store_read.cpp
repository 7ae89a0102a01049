#include <openssl/crypto.h>

#include <algorithm>
#include <limits>

#include "rams/server/store.hpp"

namespace rams::server::store {

using nlohmann::json;

namespace {
json parseOr(const std::string& text, json fallback) {
  json value = json::parse(text, nullptr, false);
  return value.is_discarded() ? fallback : value;
}

template <class S>
DeviceRow deviceRow(S& row) {
  DeviceRow out;
  out.serial = row.columnText(0);
  out.name = row.columnText(1);
  out.firmware = row.columnText(2);
  out.info = parseOr(row.columnText(3), json::object());
  out.gateway_id = row.columnText(4);
  out.first_seen_ns = row.columnInt(5);
  out.last_seen_ns = row.columnInt(6);
  out.last_batch_seq = row.columnInt(7);
  out.positive_direction = row.columnText(8);
  out.zero = row.columnIsNull(9) ? json() : parseOr(row.columnText(9), json());
  out.proposal = row.columnIsNull(10) ? json() : parseOr(row.columnText(10), json());
  const json axis = out.info.is_object() ? out.info.value("axis", json()) : json();
  if (axis.is_array() && axis.size() == 3 && axis[0].is_number() && axis[1].is_number() && axis[2].is_number()) {
    out.axis = std::array<double, 3>{axis[0].get<double>(), axis[1].get<double>(), axis[2].get<double>()};
  }
  out.invert = out.info.is_object() && out.info.value("invert", false);
  return out;
}
constexpr const char* kDeviceColumns =
    "SELECT serial, name, firmware, info, gateway_id, first_seen_ns, last_seen_ns, last_batch_seq, positive_direction, "
    "zero, proposal FROM devices ";

template <class S>
CommandRow commandRow(S& row) {
  return {row.columnInt(0),  row.columnText(1), row.columnText(2), parseOr(row.columnText(3), json::object()),
          row.columnText(4), row.columnInt(5),  row.columnText(6), row.columnText(7),
          row.columnText(8), row.columnInt(9),  row.columnInt(10)};
}
constexpr const char* kCommandColumns =
    "SELECT id, device_serial, kind, args, requested_by, timeout_ms, state, code, message, created_ns, updated_ns "
    "FROM commands ";
}  // namespace

template <class Db>
std::optional<TokenInfo> findToken(Db& db, std::string_view token) {
  // Each row's hash has a salt of its own, so there is no index to look a token up by: every active token is
  // hashed with its row's salt and compared in constant time. A deployment has tens of tokens, so this costs
  // microseconds per request. Rows from before schema v4 have no salt (plain SHA-256) and keep working.
  std::optional<TokenInfo> out;
  auto& query = db.cached("SELECT id, name, role, sha256, salt FROM tokens WHERE revoked=0");
  while (query.step()) {
    const std::string stored = query.columnText(3);
    const std::string computed = hashToken(query.columnText(4), token);
    if (stored.size() != computed.size() || CRYPTO_memcmp(stored.data(), computed.data(), stored.size()) != 0) continue;
    if (auto role = parseRole(query.columnText(2))) out = TokenInfo{query.columnInt(0), query.columnText(1), *role};
    break;
  }
  query.reset();
  return out;
}

template <class Db>
std::vector<TokenRow> listTokens(Db& db) {
  std::vector<TokenRow> out;
  auto& query = db.cached("SELECT id, name, role, created_ns, revoked, salt != '' FROM tokens ORDER BY id");
  while (query.step()) {
    out.push_back({query.columnInt(0), query.columnText(1), query.columnText(2), query.columnInt(3),
                   query.columnInt(4) != 0, query.columnInt(5) != 0});
  }
  query.reset();
  return out;
}

template <class Db>
std::vector<DeviceRow> listDevices(Db& db) {
  std::vector<DeviceRow> out;
  auto& query = db.cached(std::string(kDeviceColumns) + "ORDER BY serial");
  while (query.step()) out.push_back(deviceRow(query));
  query.reset();
  return out;
}

template <class Db>
std::optional<DeviceRow> device(Db& db, const std::string& serial) {
  auto& query = db.cached(std::string(kDeviceColumns) + "WHERE serial=?");
  query.bind(1, serial);
  std::optional<DeviceRow> out;
  if (query.step()) out = deviceRow(query);
  query.reset();
  return out;
}

template <class Db>
std::vector<proto::json::CommittedSeq> committedFor(Db& db, const std::string& gateway_id) {
  auto& query = db.cached(
      "SELECT d.serial, s.last_batch_seq FROM batch_streams s JOIN devices d ON d.id = s.device_id "
      "WHERE s.gateway_id=? AND s.last_batch_seq>0 ORDER BY d.serial");
  query.bind(1, gateway_id);
  std::vector<proto::json::CommittedSeq> out;
  while (query.step()) out.push_back({query.columnText(0), static_cast<uint64_t>(query.columnInt(1))});
  query.reset();
  return out;
}

template <class Db>
std::optional<std::string> commandRequester(Db& db, int64_t id) {
  auto& query = db.cached("SELECT requested_by FROM commands WHERE id=?");
  query.bind(1, id);
  std::optional<std::string> out;
  if (query.step()) out = query.columnText(0);
  query.reset();
  return out;
}

template <class Db>
std::optional<int64_t> deviceId(Db& db, const std::string& serial) {
  auto& query = db.cached("SELECT id FROM devices WHERE serial=?");
  query.bind(1, serial);
  std::optional<int64_t> out;
  if (query.step()) out = query.columnInt(0);
  query.reset();
  return out;
}

namespace {
template <class Db>
std::vector<TestSurface> testSurfaces(Db& db, int64_t id) {
  std::vector<TestSurface> out;
  auto& query = db.cached("SELECT device_serial, surface FROM test_surfaces WHERE test_id=? ORDER BY device_serial");
  query.bind(1, id);
  while (query.step()) out.push_back({query.columnText(0), query.columnText(1)});
  query.reset();
  return out;
}

template <class S>
TestRow testRow(S& row) {
  return {row.columnInt(0),  row.columnText(1),        row.columnText(2), row.columnText(3),
          row.columnText(4), row.columnInt(5),         row.columnOptionalInt(6), row.columnInt(7),
          {}};
}
constexpr const char* kTestColumns = "SELECT id, name, aircraft, operator, notes, start_ns, stop_ns, created_ns FROM tests ";
}  // namespace

template <class Db>
std::vector<TestRow> listTests(Db& db, const TestFilter& filter) {
  // Every filter is bound; a NULL parameter disables its condition, so one prepared statement serves all queries.
  // The CASTs give PostgreSQL each parameter's type where "? IS NULL" alone cannot (SQLite: no change).
  auto& query = db.cached(std::string(kTestColumns) +
                          "WHERE (CAST(?1 AS TEXT) IS NULL OR aircraft=?1) AND (CAST(?2 AS TEXT) IS NULL OR operator=?2) "
                          "AND (CAST(?3 AS TEXT) IS NULL OR id IN (SELECT test_id FROM test_surfaces WHERE device_serial=?3)) "
                          "AND (CAST(?4 AS TEXT) IS NULL OR (?4='running' AND stop_ns IS NULL) OR (?4='stopped' AND stop_ns IS NOT NULL)) "
                          "AND (CAST(?5 AS BIGINT) IS NULL OR stop_ns IS NULL OR stop_ns>=?5) AND (CAST(?6 AS BIGINT) IS NULL OR start_ns<=?6) "
                          "ORDER BY start_ns DESC, id DESC LIMIT ?7 OFFSET ?8");
  query.bind(1, filter.aircraft).bind(2, filter.operator_name).bind(3, filter.device).bind(4, filter.state);
  query.bind(5, filter.from_ns).bind(6, filter.to_ns).bind(7, filter.limit).bind(8, filter.offset);
  std::vector<TestRow> rows;
  while (query.step()) rows.push_back(testRow(query));
  query.reset();
  for (auto& row : rows) row.surfaces = testSurfaces(db, row.id);
  return rows;
}

template <class Db>
std::optional<TestRow> test(Db& db, int64_t id) {
  auto& query = db.cached(std::string(kTestColumns) + "WHERE id=?");
  query.bind(1, id);
  std::optional<TestRow> out;
  if (query.step()) out = testRow(query);
  query.reset();
  if (out) out->surfaces = testSurfaces(db, id);
  return out;
}

template <class Db>
std::optional<CommandRow> command(Db& db, int64_t id) {
  auto& query = db.cached(std::string(kCommandColumns) + "WHERE id=?");
  query.bind(1, id);
  std::optional<CommandRow> out;
  if (query.step()) out = commandRow(query);
  query.reset();
  return out;
}

template <class Db>
std::vector<CommandRow> listCommands(Db& db, const std::optional<std::string>& serial, int64_t limit) {
  auto& query = db.cached(std::string(kCommandColumns) + "WHERE (CAST(?1 AS TEXT) IS NULL OR device_serial=?1) ORDER BY id DESC LIMIT ?2");
  query.bind(1, serial).bind(2, limit);
  std::vector<CommandRow> out;
  while (query.step()) out.push_back(commandRow(query));
  query.reset();
  return out;
}

template <class Db>
std::vector<CalibrationRow> listCalibrations(Db& db, const std::string& serial, int64_t limit) {
  auto& query = db.cached(
      "SELECT c.id, c.command_id, c.triggered_by, c.t_ns, c.ok, c.quality, c.axis, c.result FROM calibrations c "
      "JOIN devices d ON d.id=c.device_id WHERE d.serial=? ORDER BY c.t_ns DESC, c.id DESC LIMIT ?");
  query.bind(1, serial).bind(2, limit);
  std::vector<CalibrationRow> out;
  while (query.step()) {
    json result = parseOr(query.columnText(7), json::object());
    // Rows stored before calibration became a transaction have no state: ok meant the axis was in use.
    std::string state = result.value("state", query.columnInt(4) != 0 ? "applied" : "rejected");
    out.push_back({query.columnInt(0), std::move(state), query.columnOptionalInt(1), query.columnText(2),
                   query.columnInt(3), query.columnInt(4) != 0,
                   query.columnIsNull(5) ? std::nullopt : std::optional<double>(query.columnDouble(5)),
                   query.columnIsNull(6) ? json() : parseOr(query.columnText(6), json()), std::move(result)});
  }
  query.reset();
  return out;
}

template <class Db>
std::vector<EventRow> listEvents(Db& db, const std::optional<std::string>& serial, int64_t limit) {
  auto& query = db.cached(
      "SELECT id, device_serial, kind, detail, t_ns, acked_by, acked_ns FROM events WHERE (CAST(?1 AS TEXT) IS NULL OR device_serial=?1) "
      "ORDER BY t_ns DESC, id DESC LIMIT ?2");
  query.bind(1, serial).bind(2, limit);
  std::vector<EventRow> out;
  while (query.step()) {
    out.push_back({query.columnInt(0), query.columnOptionalText(1), query.columnText(2),
                   parseOr(query.columnText(3), json::object()), query.columnInt(4), query.columnOptionalText(5),
                   query.columnOptionalInt(6)});
  }
  query.reset();
  return out;
}

namespace {
constexpr const char* kRawRange =
    "SELECT t_ns, angle_rad, sigma_rad, stationary, bias_radps, status FROM measurements "
    "WHERE device_id=? AND t_ns>=? AND t_ns<=? ORDER BY t_ns";

int64_t floorTo(int64_t value, int64_t step) {
  const int64_t q = value / step;
  return (value % step != 0 && value < 0 ? q - 1 : q) * step;
}

struct Bucket {
  bool used = false;
  double min_angle = 0, max_angle = 0;
  int64_t min_t = 0, max_t = 0;
  void add(int64_t t_min, double a_min, int64_t t_max, double a_max) {
    if (!used || a_min < min_angle || (a_min == min_angle && t_min < min_t)) {
      min_angle = a_min;
      min_t = t_min;
    }
    if (!used || a_max > max_angle || (a_max == max_angle && t_max < max_t)) {
      max_angle = a_max;
      max_t = t_max;
    }
    used = true;
  }
};

template <class Db>
int64_t estimateRows(Db& db, int64_t device_id, int64_t from_ns, int64_t to_ns) {
  auto& query = db.cached(
      "SELECT coalesce(sum(n),0) FROM measurement_summary WHERE device_id=? AND level_ns=? AND bucket_ns>=? AND "
      "bucket_ns<=?");
  query.bind(1, device_id).bind(2, kSummaryFineNs).bind(3, floorTo(from_ns, kSummaryFineNs)).bind(4, to_ns);
  query.step();
  const int64_t n = query.columnInt(0);
  query.reset();
  return n;
}
}  // namespace

template <class Db>
bool forEachMeasurement(Db& db, int64_t device_id, int64_t from_ns, int64_t to_ns,
                        const std::function<bool(const MeasurementRow&)>& row) {
  if constexpr (Db::kPostgres) {
    // A result comes whole from the server: the span is read in pages, each from after the last row of the one
    // before (t_ns is unique per device), so memory stays bounded however long the span.
    constexpr int64_t kPage = 10'000;
    auto& page = db.cached(std::string(kRawRange) + " LIMIT " + std::to_string(kPage));
    for (int64_t from = from_ns;;) {
      page.bind(1, device_id).bind(2, from).bind(3, to_ns);
      int64_t rows = 0;
      while (page.step()) {
        ++rows;
        const MeasurementRow one{page.columnInt(0), page.columnDouble(1), page.columnDouble(2), page.columnInt(3),
                                 page.columnDouble(4), page.columnInt(5)};
        if (!row(one)) {
          page.reset();
          return false;
        }
        from = one.t_ns + 1;
      }
      page.reset();
      if (rows < kPage) return true;
    }
  } else {
    auto& query = db.cached(kRawRange);
    query.bind(1, device_id).bind(2, from_ns).bind(3, to_ns);
    bool all = true;
    while (query.step()) {
      if (!row({query.columnInt(0), query.columnDouble(1), query.columnDouble(2), query.columnInt(3),
                query.columnDouble(4), query.columnInt(5)})) {
        all = false;
        break;
      }
    }
    query.reset();
    return all;
  }
}

template <class Db>
void ping(Db& db) {
  auto& query = db.cached("SELECT 1");
  query.step();
  query.reset();
}

template <class Db>
Series measurements(Db& db, int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points) {
  Series out;
  out.from_ns = from_ns;
  out.to_ns = to_ns;
  out.max_points = max_points;
  if (estimateRows(db, device_id, from_ns, to_ns) <= max_points) {
    forEachMeasurement(db, device_id, from_ns, to_ns, [&](const MeasurementRow& row) {
      out.columns.push(row.t_ns, row.angle_rad, row.sigma_rad, row.stationary != 0, row.bias_radps,
                       static_cast<std::uint16_t>(row.status));
      return true;
    });
    return out;
  }

  // Each bucket contributes its minimum and its maximum, so there are max_points/2 - 1 buckets (the alignment of
  // the first bucket to the summary grid can add one).
  const int64_t bucket_count = std::max<int64_t>(1, max_points / 2 - 1);
  const int64_t span = to_ns - from_ns + 1;
  int64_t width = std::max<int64_t>(1, (span + bucket_count - 1) / bucket_count);
  int64_t level = 0;
  if (width >= kSummaryCoarseNs) {
    level = kSummaryCoarseNs;
  } else if (width >= kSummaryFineNs) {
    level = kSummaryFineNs;
  }
  int64_t origin = from_ns;
  if (level > 0) {
    width = (width + level - 1) / level * level;  // whole summary buckets per output bucket: extrema stay exact
    origin = floorTo(from_ns, level);
  }
  const auto buckets_needed = static_cast<size_t>((to_ns - origin) / width + 1);
  std::vector<Bucket> buckets(buckets_needed);
  auto addRaw = [&](int64_t lo, int64_t hi) {
    if (lo > hi) return;
    auto& query = db.cached(kRawRange);
    query.bind(1, device_id).bind(2, lo).bind(3, hi);
    while (query.step()) {
      const int64_t t = query.columnInt(0);
      const double a = query.columnDouble(1);
      buckets[static_cast<size_t>((t - origin) / width)].add(t, a, t, a);
    }
    query.reset();
  };
  if (level == 0) {
    addRaw(from_ns, to_ns);
  } else {
    // Summary buckets fully inside [from, to]; the partial ones at both ends come from the raw rows.
    const int64_t first_full = floorTo(from_ns, level) == from_ns ? from_ns : floorTo(from_ns, level) + level;
    const int64_t end_full = floorTo(to_ns + 1, level);  // exclusive
    if (first_full >= end_full) {
      addRaw(from_ns, to_ns);
    } else {
      addRaw(from_ns, first_full - 1);
      auto& query = db.cached(
          "SELECT min_t_ns, min_angle, max_t_ns, max_angle FROM measurement_summary "
          "WHERE device_id=? AND level_ns=? AND bucket_ns>=? AND bucket_ns<? ORDER BY bucket_ns");
      query.bind(1, device_id).bind(2, level).bind(3, first_full).bind(4, end_full);
      while (query.step()) {
        const int64_t t_min = query.columnInt(0);
        buckets[static_cast<size_t>((t_min - origin) / width)].add(t_min, query.columnDouble(1), query.columnInt(2),
                                                                   query.columnDouble(3));
      }
      query.reset();
      addRaw(end_full, to_ns);
    }
  }
  auto& t = out.columns.t_ns;
  auto& angle = out.columns.angle_rad;
  for (const auto& bucket : buckets) {
    if (!bucket.used) continue;
    const bool min_first = bucket.min_t <= bucket.max_t;
    t.push_back(min_first ? bucket.min_t : bucket.max_t);
    angle.push_back(min_first ? bucket.min_angle : bucket.max_angle);
    if (bucket.min_t != bucket.max_t) {
      t.push_back(min_first ? bucket.max_t : bucket.min_t);
      angle.push_back(min_first ? bucket.max_angle : bucket.min_angle);
    }
  }
  out.downsampled = true;
  out.bucket_ns = width;
  out.origin_ns = origin;
  return out;
}


// Both backends run these statements (storage.hpp): SQLite's connection and PostgreSQL's (pg_database.hpp).
#define RAMS_INSTANTIATE_STORE_READ(Db) \
  template std::optional<TokenInfo> findToken(Db&, std::string_view token); \
  template std::vector<TokenRow> listTokens(Db&); \
  template std::vector<DeviceRow> listDevices(Db&); \
  template std::optional<DeviceRow> device(Db&, const std::string& serial); \
  template std::vector<proto::json::CommittedSeq> committedFor(Db&, const std::string& gateway_id); \
  template std::optional<std::string> commandRequester(Db&, int64_t id); \
  template std::optional<int64_t> deviceId(Db&, const std::string& serial); \
  template std::vector<TestRow> listTests(Db&, const TestFilter& filter); \
  template std::optional<TestRow> test(Db&, int64_t id); \
  template std::optional<CommandRow> command(Db&, int64_t id); \
  template std::vector<CommandRow> listCommands(Db&, const std::optional<std::string>& serial, int64_t limit); \
  template std::vector<CalibrationRow> listCalibrations(Db&, const std::string& serial, int64_t limit); \
  template std::vector<EventRow> listEvents(Db&, const std::optional<std::string>& serial, int64_t limit); \
  template Series measurements(Db&, int64_t device_id, int64_t from_ns, int64_t to_ns, int64_t max_points); \
  template bool forEachMeasurement(Db&, int64_t device_id, int64_t from_ns, int64_t to_ns, const std::function<bool(const MeasurementRow&)>& row); \
  template void ping(Db&);
RAMS_INSTANTIATE_STORE_READ(Database)
RAMS_INSTANTIATE_STORE_READ(PgDatabase)
#undef RAMS_INSTANTIATE_STORE_READ

}  // namespace rams::server::store
