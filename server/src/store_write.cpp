// Every statement that changes the server's database outside limits (store_limits.cpp): over 400 lines because
// the writes of one schema (schema.cpp) stay together, each a short function over the same prepared statements.
#include <openssl/evp.h>
#include <openssl/rand.h>

#include <algorithm>
#include <array>
#include <map>
#include <stdexcept>

#include "rams/proto/json/codec.hpp"
#include "rams/server/store.hpp"

#include "limits.hpp"

namespace rams::server {

std::optional<Role> parseRole(std::string_view text) {
  if (text == "viewer") return Role::viewer;
  if (text == "operator") return Role::operator_;
  if (text == "admin") return Role::admin;
  if (text == "gateway") return Role::gateway;
  return std::nullopt;
}

std::string roleName(Role role) {
  switch (role) {
    case Role::viewer: return "viewer";
    case Role::operator_: return "operator";
    case Role::admin: return "admin";
    case Role::gateway: return "gateway";
  }
  return "viewer";
}

bool roleAllows(Role have, Role need) {
  if (have == Role::gateway || need == Role::gateway) return have == need;
  return static_cast<int>(have) >= static_cast<int>(need);
}

namespace {
std::string hex(const unsigned char* data, size_t size) {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out;
  out.reserve(size * 2);
  for (size_t i = 0; i < size; ++i) {
    out.push_back(kDigits[data[i] >> 4]);
    out.push_back(kDigits[data[i] & 0x0f]);
  }
  return out;
}
}  // namespace

std::string newToken() {
  unsigned char bytes[32];
  if (RAND_bytes(bytes, sizeof bytes) != 1) throw std::runtime_error("RAND_bytes failed: no entropy for a token");
  return "rams_" + hex(bytes, sizeof bytes);
}

std::string hashToken(std::string_view salt, std::string_view token) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  EVP_MD_CTX* context = EVP_MD_CTX_new();
  const bool ok = context && EVP_DigestInit_ex(context, EVP_sha256(), nullptr) == 1 &&
                  EVP_DigestUpdate(context, salt.data(), salt.size()) == 1 &&
                  EVP_DigestUpdate(context, token.data(), token.size()) == 1 &&
                  EVP_DigestFinal_ex(context, digest, &length) == 1;
  EVP_MD_CTX_free(context);
  if (!ok) throw std::runtime_error("SHA-256 failed in OpenSSL: cannot hash a token");
  return hex(digest, length);
}

namespace store {

template <class Db>
int64_t ensureDevice(Db& db, const std::string& serial, int64_t now_ns) {
  auto& find = db.cached("SELECT id FROM devices WHERE serial=?");
  find.bind(1, serial);
  if (find.step()) {
    const int64_t id = find.columnInt(0);
    find.reset();
    return id;
  }
  find.reset();
  if constexpr (Db::kPostgres) {
    // Another instance may add the same device meanwhile: keep its row.
    db.cached("INSERT OR IGNORE INTO devices(serial, first_seen_ns, last_seen_ns) VALUES(?,?,?)")
        .bind(1, serial).bind(2, now_ns).bind(3, now_ns).run();
    find.bind(1, serial);
    find.step();
    const int64_t id = find.columnInt(0);
    find.reset();
    return id;
  } else {
    auto& insert = db.cached("INSERT INTO devices(serial, first_seen_ns, last_seen_ns) VALUES(?,?,?)");
    insert.bind(1, serial).bind(2, now_ns).bind(3, now_ns).run();
    return db.lastInsertId();
  }
}

namespace {
struct SummaryBucket {
  int64_t n = 0;
  double min_angle = 0, max_angle = 0;
  int64_t min_t = 0, max_t = 0;
};

void addToSummary(std::map<std::pair<int64_t, int64_t>, SummaryBucket>& buckets, int64_t level, int64_t t,
                  double angle) {
  const int64_t start = t >= 0 ? t / level * level : -((-t + level - 1) / level) * level;
  auto& bucket = buckets[{level, start}];
  if (bucket.n == 0 || angle < bucket.min_angle) {
    bucket.min_angle = angle;
    bucket.min_t = t;
  }
  if (bucket.n == 0 || angle > bucket.max_angle) {
    bucket.max_angle = angle;
    bucket.max_t = t;
  }
  ++bucket.n;
}
}  // namespace

template <class Db>
BatchOutcome writeBatch(Db& db, const std::string& serial, int64_t seq, const MeasurementColumns& columns,
                        int64_t now_ns, const std::string& gateway_id) {
  BatchOutcome outcome;
  // PostgreSQL: the device's row stays locked to the end of the transaction, so another instance with the same
  // batch waits here and then finds it committed (exactly once across instances). The same statement tells
  // whether any row of the device lies in the batch's time range (insertMeasurements).
  auto& last = db.cached(dialect<Db>(
      "SELECT id, 0 FROM devices WHERE serial=?1",
      "SELECT d.id, EXISTS (SELECT 1 FROM measurements m WHERE m.device_id = d.id AND "
      "m.t_ns BETWEEN ?2 AND ?3) FROM devices d WHERE d.serial=?1 FOR UPDATE OF d"));
  const auto lock = [&] {
    last.bind(1, serial);
    if constexpr (Db::kPostgres) {
      const auto [lo, hi] = std::minmax_element(columns.t_ns.begin(), columns.t_ns.end());
      last.bind(2, columns.size() ? *lo : 0).bind(3, columns.size() ? *hi : -1);
    }
    return last.step();
  };
  if (!lock()) {
    last.reset();
    ensureDevice(db, serial, now_ns);
    lock();
  }
  const int64_t device_id = last.columnInt(0);
  [[maybe_unused]] const bool rows_in_range = last.columnInt(1) != 0;
  last.reset();
  // A statement of its own after the lock, so that PostgreSQL reads the stream as the instance that held the
  // lock left it (a locking join would re-read only the locked row).
  auto& stream = db.cached("SELECT last_batch_seq FROM batch_streams WHERE device_id=? AND gateway_id=?");
  stream.bind(1, device_id).bind(2, gateway_id);
  const std::optional<int64_t> committed = stream.step() ? std::optional(stream.columnInt(0)) : std::nullopt;
  stream.reset();
  if (committed) {
    outcome.committed_seq = *committed;
    if (seq <= *committed) {
      outcome.duplicate_batch = true;
      return outcome;
    }
    // Exactly once by construction: a stream's last_batch_seq only ever steps by one, so every seq up to it is
    // stored.
    if (seq != *committed + 1) {
      outcome.gap = true;
      return outcome;
    }
  } else {
    // Its gateway sends its oldest batch first, so the seqs before it are no longer anywhere to be sent.
    outcome.lost_before = seq - 1;
  }
  std::map<std::pair<int64_t, int64_t>, SummaryBucket> buckets;
  if constexpr (Db::kPostgres) {
    // One multi-row statement into the day partitions (created first when new); it returns the rows it stored.
    for (const auto& [t, angle] : insertMeasurements(db, device_id, columns, rows_in_range)) {
      ++outcome.inserted;
      addToSummary(buckets, kSummaryFineNs, t, angle);
      addToSummary(buckets, kSummaryCoarseNs, t, angle);
    }
    outcome.duplicates = static_cast<int64_t>(columns.size()) - outcome.inserted;
  } else {
  auto& insert = db.cached(
      "INSERT OR IGNORE INTO measurements(device_id, t_ns, angle_rad, sigma_rad, stationary, bias_radps, status) "
      "VALUES(?,?,?,?,?,?,?)");
  for (size_t i = 0; i < columns.size(); ++i) {
    insert.bind(1, device_id)
        .bind(2, columns.t_ns[i])
        .bind(3, columns.angle_rad[i])
        .bind(4, columns.sigma_rad[i])
        .bind(5, static_cast<int64_t>(columns.stationary[i]))
        .bind(6, columns.bias_radps[i])
        .bind(7, static_cast<int64_t>(columns.status[i]));
    insert.step();
    insert.reset();
    if (db.changes() == 1) {
      ++outcome.inserted;
      addToSummary(buckets, kSummaryFineNs, columns.t_ns[i], columns.angle_rad[i]);
      addToSummary(buckets, kSummaryCoarseNs, columns.t_ns[i], columns.angle_rad[i]);
    } else {
      ++outcome.duplicates;
    }
  }
  }
  // In an upsert's SET clause every column reference is the row's old value, so the CASEs compare old vs new.
  auto& summary = db.cached(dialect<Db>(
      "INSERT INTO measurement_summary(device_id, level_ns, bucket_ns, n, min_angle, min_t_ns, max_angle, max_t_ns) "
      "VALUES(?1,?2,?3,?4,?5,?6,?7,?8) ON CONFLICT(device_id, level_ns, bucket_ns) DO UPDATE SET "
      "n = n + excluded.n, "
      "min_t_ns = CASE WHEN excluded.min_angle < min_angle THEN excluded.min_t_ns ELSE min_t_ns END, "
      "min_angle = min(min_angle, excluded.min_angle), "
      "max_t_ns = CASE WHEN excluded.max_angle > max_angle THEN excluded.max_t_ns ELSE max_t_ns END, "
      "max_angle = max(max_angle, excluded.max_angle)",
      // PostgreSQL: every bucket of the batch in one statement, a column array each, with the device's update
      // (a data-modifying WITH runs whether or not the INSERT stores a row).
      "WITH device AS (UPDATE devices SET last_batch_seq=?9, last_seen_ns=greatest(last_seen_ns, ?10), "
      "last_batch_ns=?10, gateway_id=coalesce(nullif(?11::text, ''), gateway_id) WHERE id=?1), "
      "stream AS (INSERT INTO batch_streams(device_id, gateway_id, last_batch_seq) VALUES(?1, ?11, ?9) "
      "ON CONFLICT(device_id, gateway_id) DO UPDATE SET last_batch_seq=excluded.last_batch_seq) "
      "INSERT INTO measurement_summary AS s(device_id, level_ns, bucket_ns, n, min_angle, min_t_ns, max_angle, "
      "max_t_ns) SELECT ?1, * FROM unnest(?2::bigint[], ?3::bigint[], ?4::bigint[], ?5::float8[], ?6::bigint[], "
      "?7::float8[], ?8::bigint[]) ON CONFLICT(device_id, level_ns, bucket_ns) DO UPDATE SET "
      "n = s.n + excluded.n, "
      "min_t_ns = CASE WHEN excluded.min_angle < s.min_angle THEN excluded.min_t_ns ELSE s.min_t_ns END, "
      "min_angle = least(s.min_angle, excluded.min_angle), "
      "max_t_ns = CASE WHEN excluded.max_angle > s.max_angle THEN excluded.max_t_ns ELSE s.max_t_ns END, "
      "max_angle = greatest(s.max_angle, excluded.max_angle)"));
  if constexpr (Db::kPostgres) {
    std::vector<int64_t> level, start, n, min_t, max_t;
    std::vector<double> min_angle, max_angle;
    for (const auto& [key, bucket] : buckets) {
      level.push_back(key.first);
      start.push_back(key.second);
      n.push_back(bucket.n);
      min_angle.push_back(bucket.min_angle);
      min_t.push_back(bucket.min_t);
      max_angle.push_back(bucket.max_angle);
      max_t.push_back(bucket.max_t);
    }
    summary.bind(1, device_id).bind(2, pgArray(level)).bind(3, pgArray(start)).bind(4, pgArray(n));
    summary.bind(5, pgArray(min_angle)).bind(6, pgArray(min_t)).bind(7, pgArray(max_angle)).bind(8, pgArray(max_t));
    summary.bind(9, seq).bind(10, now_ns).bind(11, gateway_id).run();
  } else {
  for (const auto& [key, bucket] : buckets) {
    summary.bind(1, device_id)
        .bind(2, key.first)
        .bind(3, key.second)
        .bind(4, bucket.n)
        .bind(5, bucket.min_angle)
        .bind(6, bucket.min_t)
        .bind(7, bucket.max_angle)
        .bind(8, bucket.max_t)
        .run();
  }
  }
  if constexpr (!Db::kPostgres) {
    db.cached("UPDATE devices SET last_batch_seq=?1, last_seen_ns=max(last_seen_ns, ?2), last_batch_ns=?2, "
              "gateway_id=coalesce(nullif(?4, ''), gateway_id) WHERE id=?3")
        .bind(1, seq).bind(2, now_ns).bind(3, device_id).bind(4, gateway_id).run();
    db.cached("INSERT INTO batch_streams(device_id, gateway_id, last_batch_seq) VALUES(?1, ?2, ?3) "
              "ON CONFLICT(device_id, gateway_id) DO UPDATE SET last_batch_seq=excluded.last_batch_seq")
        .bind(1, device_id).bind(2, gateway_id).bind(3, seq).run();
  }
  if (outcome.lost_before > 0) {
    const nlohmann::json detail{
        {"code", "not_in_server_database"},
        {"count", outcome.lost_before},
        {"message", std::string("batches 1..").append(std::to_string(outcome.lost_before))
                        .append(" of gateway ").append(gateway_id)
                        .append(" were acknowledged before, by a database that no longer holds them (restored from "
                                "an older backup, or another server's); their samples are not here")}};
    insertEvent(db, std::optional<std::string>(serial), "batches_lost", detail, now_ns);
  }
  // Excursions and the slip flag are stored in the batch's own transaction: an acknowledged batch has its events.
  if (outcome.inserted > 0) limits::observe(db, serial, columns);
  outcome.committed_seq = seq;
  return outcome;
}

template <class Db>
void deviceHello(Db& db, const std::string& serial, const std::string& firmware, const nlohmann::json& info,
                 const std::string& gateway_id, int64_t now_ns) {
  const int64_t id = ensureDevice(db, serial, now_ns);
  // The stored calibration summary survives a hello that still reports an axis (the same one, from the device).
  db.cached(dialect<Db>(
        "UPDATE devices SET firmware=?1, gateway_id=?3, last_seen_ns=?4, info=CASE "
        "WHEN json_type(?2, '$.axis') = 'array' AND json_valid(info) AND json_type(info, '$.calibration') = 'object' "
        "THEN json_set(?2, '$.calibration', json_extract(info, '$.calibration')) ELSE ?2 END WHERE id=?5",
        "UPDATE devices SET firmware=?1, gateway_id=?3, last_seen_ns=?4, info=CASE "
        "WHEN jsonb_typeof(?2::jsonb->'axis') = 'array' AND jsonb_typeof(info::jsonb->'calibration') = 'object' "
        "THEN jsonb_set(?2::jsonb, '{calibration}', info::jsonb->'calibration')::text ELSE ?2 END WHERE id=?5"))
      .bind(1, firmware)
      .bind(2, info.dump())
      .bind(3, gateway_id)
      .bind(4, now_ns)
      .bind(5, id)
      .run();
}

template <class Db>
void deviceSeen(Db& db, const std::string& serial, const std::string& gateway_id, int64_t now_ns) {
  const int64_t id = ensureDevice(db, serial, now_ns);
  db.cached(dialect<Db>("UPDATE devices SET gateway_id=?, last_seen_ns=max(last_seen_ns, ?) WHERE id=?",
                        "UPDATE devices SET gateway_id=?, last_seen_ns=greatest(last_seen_ns, ?) WHERE id=?"))
      .bind(1, gateway_id)
      .bind(2, now_ns)
      .bind(3, id)
      .run();
}

template <class Db>
bool releaseDevice(Db& db, const std::string& serial) {
  db.cached("UPDATE devices SET gateway_id='' WHERE serial=?").bind(1, serial).run();
  return db.changes() == 1;
}

template <class Db>
bool renameDevice(Db& db, const std::string& serial, const std::string& name) {
  db.cached("UPDATE devices SET name=? WHERE serial=?").bind(1, name).bind(2, serial).run();
  return db.changes() == 1;
}

template <class Db>
int64_t insertEvent(Db& db, const std::optional<std::string>& serial, const std::string& kind,
                    const nlohmann::json& detail, int64_t t_ns) {
  db.cached("INSERT OR IGNORE INTO events(device_serial, kind, detail, t_ns) VALUES(?,?,?,?)")
      .bind(1, serial)
      .bind(2, kind)
      .bind(3, detail.dump())
      .bind(4, t_ns)
      .run();
  return db.changes() == 1 ? db.lastInsertId() : 0;
}

template <class Db>
int64_t insertCommand(Db& db, const std::string& serial, const std::string& kind, const nlohmann::json& args,
                      const std::string& requested_by, int64_t timeout_ms, int64_t now_ns) {
  db.cached(
        "INSERT INTO commands(device_serial, kind, args, requested_by, timeout_ms, state, created_ns, updated_ns) "
        "VALUES(?,?,?,?,?,'pending',?,?)")
      .bind(1, serial)
      .bind(2, kind)
      .bind(3, args.dump())
      .bind(4, requested_by)
      .bind(5, timeout_ms)
      .bind(6, now_ns)
      .bind(7, now_ns)
      .run();
  return db.lastInsertId();
}

template <class Db>
void updateCommand(Db& db, int64_t id, const std::string& state, const std::string& code,
                   const std::string& message, int64_t now_ns) {
  // Phases only move on (pj::mayFollow): the instances of a relayed command store its phases each through their
  // own writer, so the requester's pending may be written after the holder's acknowledged, or the requester's
  // timed_out (the holder went silent) after the holder's done. The later phase, and the first final one, stand.
  namespace pj = rams::proto::json;
  using Phase = pj::CommandPhase;
  constexpr int kPhases = static_cast<int>(Phase::timed_out) + 1;
  static const std::array<std::string, kPhases> updates = [] {
    std::array<std::string, kPhases> out;
    for (int to = 0; to < kPhases; ++to) {
      std::string from;
      for (int p = 0; p < kPhases; ++p) {
        if (pj::mayFollow(static_cast<Phase>(p), static_cast<Phase>(to)))
          from += std::string(from.empty() ? "'" : ",'") + pj::name(static_cast<Phase>(p)) + "'";
      }
      out[to] = "UPDATE commands SET state=?, code=?, message=?, updated_ns=? WHERE id=? AND state IN (" + from + ")";
    }
    return out;
  }();
  Phase phase;
  if (!pj::fromName(state, phase)) throw std::invalid_argument("updateCommand: '" + state + "' is not a command phase");
  const std::string& update = updates[static_cast<int>(phase)];
  db.cached(update)
      .bind(1, state)
      .bind(2, code)
      .bind(3, message)
      .bind(4, now_ns)
      .bind(5, id)
      .run();
}

template <class Db>
int64_t insertCalibration(Db& db, const std::string& serial, std::optional<int64_t> command_id,
                          const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns) {
  const int64_t device_id = ensureDevice(db, serial, t_ns);
  std::optional<std::string> axis;
  if (result.contains("axis")) axis = result["axis"].dump();
  auto& insert = db.cached(
      "INSERT INTO calibrations(device_id, command_id, triggered_by, t_ns, ok, quality, axis, result) "
      "VALUES(?,?,?,?,?,?,?,?)");
  insert.bind(1, device_id).bind(2, command_id).bind(3, triggered_by).bind(4, t_ns);
  insert.bind(5, static_cast<int64_t>(result.value("ok", false) ? 1 : 0));
  if (result.contains("quality") && result["quality"].is_number()) {
    insert.bind(6, result["quality"].get<double>());
  } else {
    insert.bindNull(6);
  }
  insert.bind(7, axis).bind(8, result.dump()).run();
  const int64_t id = db.lastInsertId();
  // The device now holds the accepted axis: show it (and its quality) in the device's info at once, without
  // waiting for the next device_hello (which reports the same axis).
  if (result.value("ok", false) && axis) {
    const nlohmann::json calibration{{"id", id},
                                     {"t_ns", t_ns},
                                     {"quality", result.value("quality", nlohmann::json())},
                                     {"quality_figures", result.value("quality_figures", nlohmann::json::object())},
                                     {"triggered_by", triggered_by}};
    db.cached(dialect<Db>(
          "UPDATE devices SET info=json_set(CASE WHEN json_valid(info) THEN info ELSE '{}' END, "
          "'$.axis', json(?), '$.centre_mps2', json(?), '$.calibration', json(?)) WHERE id=?",
          "UPDATE devices SET info=(info::jsonb || jsonb_build_object('axis', ?::jsonb, 'centre_mps2', ?::jsonb, "
          "'calibration', ?::jsonb))::text WHERE id=?"))
        .bind(1, *axis)
        .bind(2, result.value("centre_mps2", nlohmann::json()).dump())
        .bind(3, calibration.dump())
        .bind(4, device_id)
        .run();
  }
  return id;
}

template <class Db>
bool setPositiveDirection(Db& db, const std::string& serial, const std::string& label) {
  db.cached("UPDATE devices SET positive_direction=? WHERE serial=?").bind(1, label).bind(2, serial).run();
  return db.changes() == 1;
}

template <class Db>
bool followZero(Db& db, const std::string& serial, const std::optional<std::array<double, 3>>& reference,
                const std::string& source, int64_t t_ns) {
  const int64_t device_id = ensureDevice(db, serial, t_ns);
  auto& read = db.cached("SELECT zero FROM devices WHERE id=?");
  read.bind(1, device_id);
  nlohmann::json old;
  if (read.step() && !read.columnIsNull(0)) old = nlohmann::json::parse(read.columnText(0), nullptr, false);
  read.reset();
  if (!old.is_object()) old = nlohmann::json();
  if (!reference) {
    if (old.is_null()) return false;
    db.cached("UPDATE devices SET zero=NULL WHERE id=?").bind(1, device_id).run();
    insertEvent(db, serial, "zero_changed", {{"reference_mps2", nullptr}, {"source", source}, {"set_by", ""}}, t_ns);
    return true;
  }
  const nlohmann::json now_reference = *reference;
  if (!old.is_null() && old.value("reference_mps2", nlohmann::json()) == now_reference) return false;
  // The device knows where its zero is, not who asked for it: the newest server command that set a zero since the
  // previous change did; none means it was set without the server (ramsctl, the field tool).
  // A zero at the first calibration stop comes from accepting (also without reset_zero, when there was no zero).
  const int64_t since = old.is_null() ? 0 : old.value("set_ns", int64_t{0});
  auto& command = db.cached(dialect<Db>(
      "SELECT requested_by, updated_ns FROM commands WHERE device_serial=?1 AND state='done' AND updated_ns>=?2 AND "
      "?3 <> 'field_tool' AND ((?3 <> 'calibration' AND kind='zero') OR (kind='accept_calibration' AND "
      "(?3 = 'calibration' OR (json_valid(args) AND json_extract(args, '$.reset_zero') = 1)))) "
      "ORDER BY updated_ns DESC, id DESC LIMIT 1",
      "SELECT requested_by, updated_ns FROM commands WHERE device_serial=?1 AND state='done' AND updated_ns>=?2 AND "
      "?3::text <> 'field_tool' AND ((?3 <> 'calibration' AND kind='zero') OR (kind='accept_calibration' AND "
      "(?3 = 'calibration' OR args::jsonb->'reset_zero' IN ('true'::jsonb, '1'::jsonb)))) "
      "ORDER BY updated_ns DESC, id DESC LIMIT 1"));
  command.bind(1, serial).bind(2, since).bind(3, source);
  std::string set_by = "field tool";
  int64_t set_ns = t_ns;
  if (command.step()) {
    set_by = command.columnText(0);
    set_ns = command.columnInt(1);
  }
  command.reset();
  const nlohmann::json zero{{"reference_mps2", now_reference}, {"source", source}, {"set_ns", set_ns}, {"set_by", set_by}};
  db.cached("UPDATE devices SET zero=? WHERE id=?").bind(1, zero.dump()).bind(2, device_id).run();
  insertEvent(db, serial, "zero_changed", zero, t_ns);
  return true;
}

template <class Db>
int64_t recordCalibration(Db& db, const std::string& serial, std::optional<int64_t> command_id,
                          const std::string& triggered_by, const std::string& state, const nlohmann::json& result,
                          int64_t t_ns) {
  nlohmann::json row = result;
  // "ok" = the device measures about this axis now; a proposal is not that yet.
  row["ok"] = state == "applied";
  row["state"] = state;
  const int64_t id = insertCalibration(db, serial, command_id, triggered_by, row, t_ns);
  const int64_t device_id = ensureDevice(db, serial, t_ns);
  if (state == "proposed") {
    nlohmann::json proposal = result;
    proposal["state"] = "proposed";
    proposal["calibration_id"] = id;
    proposal["command_id"] = command_id ? nlohmann::json(*command_id) : nlohmann::json();
    proposal["t_ns"] = t_ns;
    proposal["triggered_by"] = triggered_by;
    db.cached("UPDATE devices SET proposal=? WHERE id=?").bind(1, proposal.dump()).bind(2, device_id).run();
  } else if (state == "applied" || state == "discarded" || state == "expired") {
    db.cached("UPDATE devices SET proposal=NULL WHERE id=?").bind(1, device_id).run();
  }
  // Who answered the proposal: the newest accept or discard command of the device that the device did not refuse
  // (its result and the device's answer can arrive in either order); an expiry is the device's own timeout.
  nlohmann::json answered_by;
  if (state == "applied" || state == "discarded") {
    auto& answer = db.cached(
        "SELECT requested_by FROM commands WHERE device_serial=? AND kind=? AND state NOT IN ('failed', 'timed_out') "
        "AND created_ns>=? ORDER BY id DESC LIMIT 1");
    answer.bind(1, serial).bind(2, state == "applied" ? "accept_calibration" : "discard_calibration")
        .bind(3, t_ns - 600'000'000'000);
    answered_by = answer.step() ? nlohmann::json(answer.columnText(0)) : nlohmann::json("field tool");
    answer.reset();
  } else if (state == "expired") {
    answered_by = "nobody: the device dropped the proposal after its timeout";
  }
  insertEvent(db, serial, "calibration_" + state,
              {{"calibration_id", id},
               {"answered_by", answered_by},
               {"command_id", command_id ? nlohmann::json(*command_id) : nlohmann::json()},
               {"by", triggered_by},
               {"reason", result.value("reason", "")},
               {"weak", result.value("weak", false)},
               {"weak_reasons", result.value("weak_reasons", nlohmann::json::array())},
               {"zero_action", result.value("zero_action", "kept")}},
              t_ns);
  return id;
}

template <class Db>
void clearProposal(Db& db, const std::string& serial) {
  db.cached("UPDATE devices SET proposal=NULL WHERE serial=? AND proposal IS NOT NULL").bind(1, serial).run();
}

template <class Db>
int64_t createTest(Db& db, const nlohmann::json& body, int64_t now_ns) {
  const int64_t start = body.value("start_ns", now_ns);
  db.cached("INSERT INTO tests(name, aircraft, operator, notes, start_ns, created_ns) VALUES(?,?,?,?,?,?)")
      .bind(1, body.value("name", std::string()))
      .bind(2, body.value("aircraft", std::string()))
      .bind(3, body.value("operator", std::string()))
      .bind(4, body.value("notes", std::string()))
      .bind(5, start)
      .bind(6, now_ns)
      .run();
  const int64_t id = db.lastInsertId();
  auto& surface = db.cached("INSERT OR IGNORE INTO test_surfaces(test_id, device_serial, surface) VALUES(?,?,?)");
  for (const auto& entry : body.value("surfaces", nlohmann::json::array())) {
    surface.bind(1, id).bind(2, entry.value("device", std::string())).bind(3, entry.value("surface", std::string()));
    surface.run();
  }
  return id;
}

template <class Db>
bool stopTest(Db& db, int64_t id, int64_t now_ns) {
  db.cached("UPDATE tests SET stop_ns=? WHERE id=? AND stop_ns IS NULL").bind(1, now_ns).bind(2, id).run();
  return db.changes() == 1;
}

template <class Db>
bool deleteTest(Db& db, int64_t id) {
  db.cached("DELETE FROM test_surfaces WHERE test_id=?").bind(1, id).run();
  db.cached("DELETE FROM tests WHERE id=?").bind(1, id).run();
  return db.changes() == 1;
}

template <class Db>
int64_t applyRetention(Db& db, int64_t cutoff_ns) {
  if constexpr (Db::kPostgres) {
    // Whole days only: a day's partition goes once all of it is older than the cutoff; its summaries with it.
    const auto [removed, dropped_until] = dropDaysBefore(db, cutoff_ns);
    db.cached("DELETE FROM measurement_summary WHERE bucket_ns+level_ns<=?").bind(1, dropped_until).run();
    db.cached("DELETE FROM events WHERE t_ns<?").bind(1, cutoff_ns).run();
    return removed;
  }
  auto& devices = db.cached("SELECT id FROM devices");
  std::vector<int64_t> ids;
  while (devices.step()) ids.push_back(devices.columnInt(0));
  devices.reset();
  int64_t removed = 0;
  for (const int64_t id : ids) {
    db.cached("DELETE FROM measurements WHERE device_id=? AND t_ns<?").bind(1, id).bind(2, cutoff_ns).run();
    removed += db.changes();
    db.cached("DELETE FROM measurement_summary WHERE device_id=? AND level_ns=? AND bucket_ns+level_ns<=?")
        .bind(1, id).bind(2, kSummaryFineNs).bind(3, cutoff_ns).run();
    db.cached("DELETE FROM measurement_summary WHERE device_id=? AND level_ns=? AND bucket_ns+level_ns<=?")
        .bind(1, id).bind(2, kSummaryCoarseNs).bind(3, cutoff_ns).run();
  }
  db.cached("DELETE FROM events WHERE t_ns<?").bind(1, cutoff_ns).run();
  return removed;
}

template <class Db>
int64_t addToken(Db& db, const std::string& name, Role role, std::string_view token, int64_t now_ns) {
  unsigned char salt[16];
  if (RAND_bytes(salt, sizeof salt) != 1) throw std::runtime_error("RAND_bytes failed: no entropy for a token salt");
  const std::string salt_hex = hex(salt, sizeof salt);
  db.cached("INSERT INTO tokens(name, role, sha256, salt, created_ns) VALUES(?,?,?,?,?)")
      .bind(1, name)
      .bind(2, roleName(role))
      .bind(3, hashToken(salt_hex, token))
      .bind(4, salt_hex)
      .bind(5, now_ns)
      .run();
  return db.lastInsertId();
}

template <class Db>
bool revokeToken(Db& db, int64_t id) {
  db.cached("UPDATE tokens SET revoked=1 WHERE id=? AND revoked=0").bind(1, id).run();
  return db.changes() == 1;
}


// Both backends run these statements (storage.hpp): SQLite's connection and PostgreSQL's (pg_database.hpp).
#define RAMS_INSTANTIATE_STORE_WRITE(Db) \
  template int64_t ensureDevice(Db&, const std::string& serial, int64_t now_ns); \
  template BatchOutcome writeBatch(Db&, const std::string& serial, int64_t seq, const MeasurementColumns& columns, int64_t now_ns, const std::string& gateway_id); \
  template void deviceHello(Db&, const std::string& serial, const std::string& firmware, const nlohmann::json& info, const std::string& gateway_id, int64_t now_ns); \
  template void deviceSeen(Db&, const std::string& serial, const std::string& gateway_id, int64_t now_ns); \
  template bool renameDevice(Db&, const std::string& serial, const std::string& name); \
  template bool setPositiveDirection(Db&, const std::string& serial, const std::string& label); \
  template bool followZero(Db&, const std::string& serial, const std::optional<std::array<double, 3>>& reference, const std::string& source, int64_t t_ns); \
  template int64_t recordCalibration(Db&, const std::string& serial, std::optional<int64_t> command_id, const std::string& triggered_by, const std::string& state, const nlohmann::json& result, int64_t t_ns); \
  template void clearProposal(Db&, const std::string& serial); \
  template int64_t insertEvent(Db&, const std::optional<std::string>& serial, const std::string& kind, const nlohmann::json& detail, int64_t t_ns); \
  template int64_t insertCommand(Db&, const std::string& serial, const std::string& kind, const nlohmann::json& args, const std::string& requested_by, int64_t timeout_ms, int64_t now_ns); \
  template void updateCommand(Db&, int64_t id, const std::string& state, const std::string& code, const std::string& message, int64_t now_ns); \
  template int64_t insertCalibration(Db&, const std::string& serial, std::optional<int64_t> command_id, const std::string& triggered_by, const nlohmann::json& result, int64_t t_ns); \
  template int64_t createTest(Db&, const nlohmann::json& body, int64_t now_ns); \
  template bool stopTest(Db&, int64_t id, int64_t now_ns); \
  template bool deleteTest(Db&, int64_t id); \
  template int64_t applyRetention(Db&, int64_t cutoff_ns); \
  template int64_t addToken(Db&, const std::string& name, Role role, std::string_view token, int64_t now_ns); \
  template bool revokeToken(Db&, int64_t id); \
  template bool releaseDevice(Db&, const std::string& serial);
RAMS_INSTANTIATE_STORE_WRITE(Database)
RAMS_INSTANTIATE_STORE_WRITE(PgDatabase)
#undef RAMS_INSTANTIATE_STORE_WRITE

}  // namespace store
}  // namespace rams::server
