#include "rest_json.hpp"

#include "rams/proto/json/codec.hpp"

namespace rams::server::rest {

using nlohmann::json;

namespace {
template <class T>
json orNull(const std::optional<T>& value) {
  return value ? json(*value) : json();
}
}  // namespace

json toJson(const DeviceRow& d) {
  return {{"serial", d.serial},
          {"name", d.name},
          {"firmware", d.firmware},
          {"info", d.info},
          {"gateway_id", d.gateway_id},
          {"first_seen_ns", d.first_seen_ns},
          {"last_seen_ns", d.last_seen_ns},
          {"last_batch_seq", d.last_batch_seq},
          {"positive_direction", d.positive_direction},
          {"zero", d.zero},
          {"proposal", d.proposal},
          {"invert", d.invert}};
}

json toJson(const LiveStatus& live) {
  if (!live.known) return {{"link", "down"}, {"connected", false}};
  const auto& s = live.link_stats;
  return {{"link", proto::json::name(live.link)},
          {"connected", live.connected},
          {"gateway_id", live.gateway_id},
          {"last_seen_ns", live.last_seen_ns},
          {"last_t_ns", live.last_t_ns},
          {"last_angle_rad", live.last_angle_rad},
          {"stationary", live.stationary},
          {"link_stats",
           {{"frames", s.frames}, {"crc_errors", s.crc_errors}, {"oversize", s.oversize},
            {"unknown_type", s.unknown_type}, {"malformed", s.malformed}, {"bad_version", s.bad_version},
            {"cobs_errors", s.cobs_errors}, {"runts", s.runts}, {"dropped_bytes", s.dropped_bytes}}}};
}

json toJson(const CommandRow& c) {
  return {{"id", c.id},           {"device", c.device},     {"kind", c.kind},
          {"args", c.args},       {"requested_by", c.requested_by}, {"timeout_ms", c.timeout_ms},
          {"state", c.state},     {"code", c.code},         {"message", c.message},
          {"created_ns", c.created_ns}, {"updated_ns", c.updated_ns}};
}

json toJson(const TestRow& t) {
  json surfaces = json::array();
  for (const auto& s : t.surfaces) surfaces.push_back({{"device", s.device}, {"surface", s.surface}});
  return {{"id", t.id},
          {"name", t.name},
          {"aircraft", t.aircraft},
          {"operator", t.operator_name},
          {"notes", t.notes},
          {"start_ns", t.start_ns},
          {"stop_ns", orNull(t.stop_ns)},
          {"state", t.stop_ns ? "stopped" : "running"},
          {"created_ns", t.created_ns},
          {"surfaces", std::move(surfaces)}};
}

json toJson(const CalibrationRow& c) {
  return {{"id", c.id},
          {"state", c.state},
          {"command_id", orNull(c.command_id)},
          {"triggered_by", c.triggered_by},
          {"t_ns", c.t_ns},
          {"ok", c.ok},
          {"quality", orNull(c.quality)},
          {"axis", c.axis},
          {"result", c.result}};
}

json toJson(const EventRow& e) {
  return {{"id", e.id},
          {"device", orNull(e.device)},
          {"kind", e.kind},
          {"detail", e.detail},
          {"t_ns", e.t_ns},
          {"acked_by", orNull(e.acked_by)},
          {"acked_ns", orNull(e.acked_ns)}};
}

json toJson(const TokenRow& t) {
  return {{"id", t.id}, {"name", t.name}, {"role", t.role}, {"created_ns", t.created_ns}, {"revoked", t.revoked},
          {"salted", t.salted}};
}

json toJson(const Series& s) {
  const auto& c = s.columns;
  json out{{"from_ns", s.from_ns}, {"to_ns", s.to_ns},         {"max_points", s.max_points},
           {"downsampled", s.downsampled}, {"bucket_ns", s.bucket_ns}, {"count", c.t_ns.size()},
           {"t_ns", c.t_ns},       {"angle_rad", c.angle_rad}};
  if (s.origin_ns) out["origin_ns"] = *s.origin_ns;
  if (!s.downsampled) {
    out["sigma_rad"] = c.sigma_rad;
    out["stationary"] = c.stationary;
    out["bias_radps"] = c.bias_radps;
    out["status"] = c.status;
  }
  return out;
}

json toJson(const limits::StoredLimits& stored) {
  json out = limits::document(stored.limits);
  out["updated_ns"] = stored.updated_ns;
  out["updated_by"] = stored.updated_by;
  return out;
}

json toJson(const limits::EffectiveLimits& effective) {
  return {{"limits", effective.stored ? toJson(*effective.stored) : json()},
          {"scope", effective.scope ? json(effective.scope) : json()}};
}

json toJson(const limits::AuditRow& entry) {
  return {{"id", entry.id},         {"t_ns", entry.t_ns},     {"who", entry.who},    {"action", entry.action},
          {"target", entry.target}, {"before", entry.before}, {"after", entry.after}};
}

}  // namespace rams::server::rest
