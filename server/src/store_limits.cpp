#include "limits.hpp"

#include <cmath>
#include <numbers>
#include <utility>

#include "rams/core/types.hpp"
#include "rams/server/pg_database.hpp"

namespace rams::server::limits {

using store::dialect;

using nlohmann::json;

namespace {

double angleField(const json& body, const char* name, double bound) {
  if (!body.contains(name)) throw Invalid(std::string("field '") + name + "' is required");
  if (!body[name].is_number()) throw Invalid(std::string("field '") + name + "' must be a number (rad)");
  const double value = body[name].get<double>();
  if (!std::isfinite(value) || std::abs(value) > bound) {
    throw Invalid(std::string("field '") + name + "' must be finite and within +-" + std::to_string(bound) + " rad");
  }
  return value;
}

// A test's override is stored with its id, a device's own limits with 0 (SQLite's NULL is never equal to NULL,
// so a key with NULL could not be unique).
int64_t scopeKey(std::optional<int64_t> test_id) { return test_id.value_or(0); }

std::string target(const std::string& serial, std::optional<int64_t> test_id) {
  return test_id ? "test " + std::to_string(*test_id) + " surface " + serial : "device " + serial;
}

}  // namespace

json document(const Limits& l) {
  return {{"min_rad", l.min_rad}, {"max_rad", l.max_rad}, {"tolerance_rad", l.tolerance_rad},
          {"max_rate_radps", l.max_rate_radps > 0 ? json(l.max_rate_radps) : json()}};
}

namespace {

// What a batch's observation starts from, read in one statement (a round trip per batch, not five): the limits
// that apply to samples now (a running test's override of this surface, else the device's own), the open limit
// and rate excursions (end_ns still null), and the device's last stored sample before the batch.
struct BatchContext {
  std::optional<Limits> limits;
  std::optional<std::pair<int64_t, json>> open_limit, open_rate;  // event id, detail
  struct Sample {
    int64_t t_ns;
    double angle_rad;
    int64_t status;
  };
  std::optional<Sample> previous;
};

template <class Db>
BatchContext batchContext(Db& db, const std::string& serial, int64_t first_t_ns) {
  // The open excursion of a kind, newest first; SQLite's and PostgreSQL's JSON test of end_ns.
  const auto open = [](const char* kind) {
    return std::string("(SELECT id, detail FROM events WHERE device_serial=?1 AND kind='") + kind + "' AND " +
           dialect<Db>("json_extract(detail, '$.end_ns') IS NULL", "detail::jsonb->>'end_ns' IS NULL") +
           " ORDER BY id DESC LIMIT 1)";
  };
  static const std::string sql =
      "SELECT l.min_rad, l.max_rad, l.tolerance_rad, l.max_rate_radps, el.id, el.detail, er.id, er.detail, "
      "p.t_ns, p.angle_rad, p.status FROM (SELECT 1) AS one "
      "LEFT JOIN (SELECT l.min_rad, l.max_rad, l.tolerance_rad, l.max_rate_radps FROM limits l "
      "LEFT JOIN test_surfaces s ON s.test_id = l.test_id AND s.device_serial = l.device_serial "
      "LEFT JOIN tests t ON t.id = l.test_id "
      "WHERE l.device_serial = ?1 AND (l.test_id = 0 OR (t.stop_ns IS NULL AND s.test_id IS NOT NULL)) "
      "ORDER BY l.test_id DESC LIMIT 1) AS l ON 1=1 "
      "LEFT JOIN " + open("limit_excursion") + " AS el ON 1=1 "
      "LEFT JOIN " + open("rate_excursion") + " AS er ON 1=1 "
      // The device's id as a value, not a join: then both engines walk its primary key (device_id, t_ns) backwards
      // from ?2 and stop at the first row. (Joined, PostgreSQL sorts every row of the device to find it.)
      "LEFT JOIN (SELECT t_ns, angle_rad, status FROM measurements WHERE device_id = "
      "(SELECT id FROM devices WHERE serial=?1) AND t_ns<?2 ORDER BY t_ns DESC LIMIT 1) AS p ON 1=1";
  auto& query = db.cached(sql);
  query.bind(1, serial).bind(2, first_t_ns);
  BatchContext context;
  if (query.step()) {
    if (!query.columnIsNull(0)) {
      context.limits = Limits{query.columnDouble(0), query.columnDouble(1), query.columnDouble(2), query.columnDouble(3)};
    }
    if (!query.columnIsNull(4)) context.open_limit.emplace(query.columnInt(4), json::parse(query.columnText(5), nullptr, false));
    if (!query.columnIsNull(6)) context.open_rate.emplace(query.columnInt(6), json::parse(query.columnText(7), nullptr, false));
    if (!query.columnIsNull(8)) {
      context.previous = BatchContext::Sample{query.columnInt(8), query.columnDouble(9), query.columnInt(10)};
    }
  }
  query.reset();
  return context;
}

template <class Db>
std::string surfaceName(Db& db, const std::string& serial) {
  auto& query = db.cached("SELECT name FROM devices WHERE serial = ?");
  query.bind(1, serial);
  std::string name = query.step() ? query.columnText(0) : std::string();
  query.reset();
  return name.empty() ? serial : name;
}

// Rate between consecutive samples with a meaningful angle (a sample without one breaks the chain), beyond
// max_rate_radps: one rate_excursion while it lasts, its peak (signed, rad/s) following, ended by the first rate
// back within. The previous batch's last sample pairs with this batch's first.
template <class Db>
void observeRate(Db& db, const std::string& serial, const MeasurementColumns& columns, const Limits& l,
                 BatchContext& context) {
  using core::AngleStatus;
  const auto meaningful = [](int64_t status) {
    return (status & AngleStatus::axis_valid) && !(status & AngleStatus::awaiting_stop);
  };
  std::optional<std::pair<int64_t, double>> previous;  // t_ns, angle_rad
  if (context.previous && meaningful(context.previous->status)) {
    previous.emplace(context.previous->t_ns, context.previous->angle_rad);
  }
  auto& open = context.open_rate;
  bool changed = false;
  const auto save = [&] {
    db.cached("UPDATE events SET detail=? WHERE id=?").bind(1, open->second.dump()).bind(2, open->first).run();
    changed = false;
  };
  for (size_t i = 0; i < columns.size(); ++i) {
    const int64_t t = columns.t_ns[i];
    if (!meaningful(columns.status[i])) {
      previous.reset();
      continue;
    }
    const double a = columns.angle_rad[i];
    const auto before = previous;
    previous.emplace(t, a);
    if (!before || t <= before->first) continue;
    // The shorter way round: a reading that crosses +-pi moved a little, not almost a full turn.
    const double rate = std::remainder(a - before->second, 2 * std::numbers::pi) / (static_cast<double>(t - before->first) / 1e9);
    const bool over = std::abs(rate) > l.max_rate_radps;
    if (open && over) {
      if (std::abs(rate) > std::abs(open->second.value("peak_radps", 0.0))) {
        open->second["peak_radps"] = rate;
        open->second["peak_ns"] = t;
        changed = true;
      }
    } else if (open) {
      open->second["end_ns"] = t;
      save();
      open.reset();
    } else if (over) {
      json detail = {{"surface", surfaceName(db, serial)}, {"limit_radps", l.max_rate_radps}, {"start_ns", t},
                     {"end_ns", nullptr}, {"peak_radps", rate}, {"peak_ns", t}};
      const int64_t id = store::insertEvent(db, serial, "rate_excursion", detail, t);
      if (id > 0) open.emplace(id, std::move(detail));
    }
  }
  if (open && changed) save();
}

}  // namespace

Limits parse(const json& body) {
  if (!body.is_object()) throw Invalid("request body must be a JSON object");
  constexpr double pi = std::numbers::pi;
  Limits l{angleField(body, "min_rad", pi), angleField(body, "max_rad", pi),
           body.contains("tolerance_rad") ? angleField(body, "tolerance_rad", pi) : 0.0};
  if (!(l.min_rad < l.max_rad)) throw Invalid("'min_rad' must be less than 'max_rad'");
  if (l.tolerance_rad < 0 || !(2 * l.tolerance_rad < l.max_rad - l.min_rad)) {
    throw Invalid("'tolerance_rad' must be >= 0 and less than half of max_rad - min_rad");
  }
  if (body.contains("max_rate_radps") && !body["max_rate_radps"].is_null()) {
    const json& rate = body["max_rate_radps"];
    if (!rate.is_number()) throw Invalid("field 'max_rate_radps' must be a number (rad/s) or null");
    l.max_rate_radps = rate.get<double>();
    if (!std::isfinite(l.max_rate_radps) || l.max_rate_radps < 0 || l.max_rate_radps > kMaxRateRadps) {
      throw Invalid("field 'max_rate_radps' must be within [0, " + std::to_string(kMaxRateRadps) + "] rad/s (0: none)");
    }
  }
  for (const auto& [key, value] : body.items()) {
    if (key != "min_rad" && key != "max_rad" && key != "tolerance_rad" && key != "max_rate_radps") {
      throw Invalid("unknown field '" + key + "'");
    }
  }
  return l;
}

template <class Db>
std::optional<StoredLimits> get(Db& db, const std::string& serial, std::optional<int64_t> test_id) {
  auto& query = db.cached(
      "SELECT min_rad, max_rad, tolerance_rad, updated_ns, updated_by, max_rate_radps FROM limits "
      "WHERE device_serial=? AND test_id=?");
  query.bind(1, serial).bind(2, scopeKey(test_id));
  std::optional<StoredLimits> out;
  if (query.step()) {
    out = StoredLimits{{query.columnDouble(0), query.columnDouble(1), query.columnDouble(2), query.columnDouble(5)},
                       query.columnInt(3), query.columnText(4)};
  }
  query.reset();
  return out;
}

template <class Db>
StoredLimits set(Db& db, const std::string& serial, std::optional<int64_t> test_id, const Limits& l,
                 const std::string& who, int64_t now_ns) {
  const auto before = get(db, serial, test_id);
  db.cached(
        "INSERT INTO limits(device_serial, test_id, min_rad, max_rad, tolerance_rad, updated_ns, updated_by, "
        "max_rate_radps) VALUES(?1,?2,?3,?4,?5,?6,?7,?8) ON CONFLICT(device_serial, test_id) DO UPDATE SET "
        "min_rad=?3, max_rad=?4, tolerance_rad=?5, updated_ns=?6, updated_by=?7, max_rate_radps=?8")
      .bind(1, serial)
      .bind(2, scopeKey(test_id))
      .bind(3, l.min_rad)
      .bind(4, l.max_rad)
      .bind(5, l.tolerance_rad)
      .bind(6, now_ns)
      .bind(7, who)
      .bind(8, l.max_rate_radps)
      .run();
  audit(db, who, "limits_set", target(serial, test_id), before ? document(before->limits) : json(), document(l), now_ns);
  return *get(db, serial, test_id);
}

template <class Db>
bool remove(Db& db, const std::string& serial, std::optional<int64_t> test_id, const std::string& who,
            int64_t now_ns) {
  const auto before = get(db, serial, test_id);
  if (!before) return false;
  db.cached("DELETE FROM limits WHERE device_serial=? AND test_id=?").bind(1, serial).bind(2, scopeKey(test_id)).run();
  audit(db, who, "limits_deleted", target(serial, test_id), document(before->limits), json(), now_ns);
  return true;
}

template <class Db>
void audit(Db& db, const std::string& who, const std::string& action, const std::string& what,
           const json& before, const json& after, int64_t now_ns) {
  db.cached("INSERT INTO audit(t_ns, who, action, target, before, after) VALUES(?,?,?,?,?,?)")
      .bind(1, now_ns)
      .bind(2, who)
      .bind(3, action)
      .bind(4, what)
      .bind(5, before.dump())
      .bind(6, after.dump())
      .run();
}

template <class Db>
std::vector<AuditRow> auditList(Db& db, int64_t limit) {
  auto& query = db.cached("SELECT id, t_ns, who, action, target, before, after FROM audit ORDER BY id DESC LIMIT ?");
  query.bind(1, limit);
  std::vector<AuditRow> out;
  while (query.step()) {
    out.push_back({query.columnInt(0), query.columnInt(1), query.columnText(2), query.columnText(3),
                   query.columnText(4), json::parse(query.columnText(5), nullptr, false),
                   json::parse(query.columnText(6), nullptr, false)});
  }
  query.reset();
  return out;
}

template <class Db>
std::optional<bool> acknowledge(Db& db, int64_t event_id, const std::string& who, int64_t now_ns) {
  auto& query = db.cached("SELECT kind, device_serial, acked_by FROM events WHERE id=?");
  query.bind(1, event_id);
  if (!query.step()) {
    query.reset();
    return std::nullopt;
  }
  const bool acked = !query.columnIsNull(2);
  // Appended piece by piece: GCC 12 at -O3 reports a false -Wrestrict for "literal" + std::string&&.
  std::string what = "event " + std::to_string(event_id) + " (" + query.columnText(0);
  if (!query.columnIsNull(1)) what.append(" ").append(query.columnText(1));
  what += ")";
  query.reset();
  if (acked) return false;
  db.cached("UPDATE events SET acked_by=?, acked_ns=? WHERE id=?").bind(1, who).bind(2, now_ns).bind(3, event_id).run();
  audit(db, who, "event_acknowledged", what, json(), {{"acked_by", who}, {"acked_ns", now_ns}}, now_ns);
  return true;
}

template <class Db>
void observe(Db& db, const std::string& serial, const MeasurementColumns& columns) {
  using core::AngleStatus;
  if (columns.size() == 0) return;
  auto context = batchContext(db, serial, columns.t_ns[0]);
  const auto& l = context.limits;
  std::optional<int64_t> open_id;
  json detail;
  if (context.open_limit) {
    open_id = context.open_limit->first;
    detail = std::move(context.open_limit->second);
  }
  const auto save = [&] {
    db.cached("UPDATE events SET detail=? WHERE id=?").bind(1, detail.dump()).bind(2, *open_id).run();
  };
  bool slip = context.previous && (context.previous->status & AngleStatus::slip_suspected);
  bool changed = false;
  for (size_t i = 0; i < columns.size(); ++i) {
    const int64_t t = columns.t_ns[i];
    const auto status = columns.status[i];
    const bool now_slip = status & AngleStatus::slip_suspected;
    if (now_slip && !slip) store::insertEvent(db, serial, "slip_suspected", json::object(), t);
    slip = now_slip;
    // Only an angle that means something can pass a limit (no axis, or waiting for a stop: no reading).
    const bool valid = (status & AngleStatus::axis_valid) && !(status & AngleStatus::awaiting_stop);
    if (!valid || !l) continue;
    const double a = columns.angle_rad[i];
    const char* side = a > l->max_rad ? "max" : a < l->min_rad ? "min" : nullptr;
    if (open_id) {
      if (side && detail.value("limit", "") == side) {
        const double over = std::abs(a - detail.value("limit_rad", 0.0));
        if (over > std::abs(detail.value("peak_rad", 0.0) - detail.value("limit_rad", 0.0))) {
          detail["peak_rad"] = a;
          detail["peak_ns"] = t;
          changed = true;
        }
        continue;
      }
      detail["end_ns"] = t;  // back inside (or straight across to the other limit: that is a new excursion)
      save();
      changed = false;
      open_id.reset();
    }
    if (side) {
      detail = {{"surface", surfaceName(db, serial)}, {"limit", side},
                {"limit_rad", side[1] == 'a' ? l->max_rad : l->min_rad}, {"start_ns", t}, {"end_ns", nullptr},
                {"peak_rad", a}, {"peak_ns", t}};
      const int64_t id = store::insertEvent(db, serial, "limit_excursion", detail, t);
      if (id > 0) open_id = id;
    }
  }
  if (open_id && changed) save();
  if (l && l->max_rate_radps > 0) observeRate(db, serial, columns, *l, context);
}

template <class Db>
void checkStale(Db& db, int64_t now_ns, int64_t stale_ns) {
  // When the newest batch arrived, by the server's clock (device times can be anything; hellos and link status
  // move last_seen_ns but bring no sample).
  auto& devices = db.cached(dialect<Db>(
      "SELECT d.serial, d.last_batch_ns, "
      "(SELECT e.id FROM events e WHERE e.device_serial = d.serial AND e.kind = 'data_stale' "
      " AND json_extract(e.detail, '$.end_ns') IS NULL ORDER BY e.id DESC LIMIT 1) FROM devices d",
      "SELECT d.serial, d.last_batch_ns, "
      "(SELECT e.id FROM events e WHERE e.device_serial = d.serial AND e.kind = 'data_stale' "
      " AND e.detail::jsonb->>'end_ns' IS NULL ORDER BY e.id DESC LIMIT 1) FROM devices d"));
  struct Row {
    std::string serial;
    int64_t last;
    std::optional<int64_t> open;
  };
  std::vector<Row> rows;
  while (devices.step()) {
    if (devices.columnIsNull(1)) continue;  // never sent a batch: nothing went quiet
    rows.push_back({devices.columnText(0), devices.columnInt(1),
                    devices.columnIsNull(2) ? std::nullopt : std::optional<int64_t>(devices.columnInt(2))});
  }
  devices.reset();
  for (const auto& row : rows) {
    const bool quiet = now_ns - row.last > stale_ns;
    if (quiet && !row.open) {
      store::insertEvent(db, row.serial, "data_stale",
                         {{"last_batch_ns", row.last}, {"stale_after_s", static_cast<double>(stale_ns) / 1e9}, {"end_ns", nullptr}},
                         row.last + stale_ns);
    } else if (!quiet && row.open) {
      db.cached(dialect<Db>("UPDATE events SET detail = json_set(detail, '$.end_ns', ?) WHERE id = ?",
                            "UPDATE events SET detail = jsonb_set(detail::jsonb, '{end_ns}', to_jsonb(?::bigint))::text "
                            "WHERE id = ?"))
          .bind(1, row.last).bind(2, *row.open).run();
    }
  }
}


// Both backends run these statements (storage.hpp): SQLite's connection and PostgreSQL's (pg_database.hpp).
#define RAMS_INSTANTIATE_STORE_LIMITS(Db) \
  template std::optional<StoredLimits> get(Db&, const std::string& serial, std::optional<int64_t> test_id); \
  template StoredLimits set(Db&, const std::string& serial, std::optional<int64_t> test_id, const Limits& limits, const std::string& who, int64_t now_ns); \
  template bool remove(Db&, const std::string& serial, std::optional<int64_t> test_id, const std::string& who, int64_t now_ns); \
  template void audit(Db&, const std::string& who, const std::string& action, const std::string& target, const nlohmann::json& before, const nlohmann::json& after, int64_t now_ns); \
  template std::vector<AuditRow> auditList(Db&, int64_t limit); \
  template std::optional<bool> acknowledge(Db&, int64_t event_id, const std::string& who, int64_t now_ns); \
  template void observe(Db&, const std::string& serial, const MeasurementColumns& columns); \
  template void checkStale(Db&, int64_t now_ns, int64_t stale_ns);
RAMS_INSTANTIATE_STORE_LIMITS(Database)
RAMS_INSTANTIATE_STORE_LIMITS(PgDatabase)
#undef RAMS_INSTANTIATE_STORE_LIMITS

}  // namespace rams::server::limits
