// Travel and rate limits of a device or of a test's surface (limits.hpp), the events they and the devices raise,
// acknowledging an alarm, and the audit trail of both.
#include "limits.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

namespace {

// A device's own limits (no {id} in the path), or a test's override for one of its surfaces.
std::optional<int64_t> limitsScope(Call& call, const std::string& serial) {
  if (!call.path.contains("id")) {
    requireDevice(call, serial);
    return std::nullopt;
  }
  const TestRow test = requireTest(call);
  for (const auto& surface : test.surfaces) {
    if (surface.device == serial) return test.id;
  }
  throw ApiError{http::status::not_found, "not_found", "device '" + serial + "' is not a surface of test " + call.path.at("id")};
}

ApiResult getLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  return ok(rest::toJson(call.db.effectiveLimits(serial, limitsScope(call, serial))), call);
}

ApiResult putLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  const auto scope = limitsScope(call, serial);
  limits::Limits values;
  try {
    values = limits::parse(parseBody(call));
  } catch (const limits::Invalid& error) {
    throw ApiError{http::status::bad_request, "bad_body", error.what()};
  }
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  const auto stored =
      write<limits::StoredLimits>(call, [=](Store& db) { return db.setLimits(serial, scope, values, who, now); });
  log(LogLevel::info, "limits_set", {{"device", serial}, {"test", scope ? json(*scope) : json()}, {"by", who}});
  return ok(rest::toJson(limits::EffectiveLimits{stored, scope ? "test" : "device"}), call);
}

ApiResult deleteLimits(Call& call) {
  const std::string serial = call.path.at("serial");
  const auto scope = limitsScope(call, serial);
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  if (!write<bool>(call, [=](Store& db) { return db.removeLimits(serial, scope, who, now); })) {
    throw ApiError{http::status::not_found, "not_found", "no limits are set there"};
  }
  return ok({{"deleted", true}}, call);
}

ApiResult acknowledgeEvent(Call& call) {
  const int64_t id = parseInteger("event id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
  const std::string who = call.who.name;
  const int64_t now = nowNs();
  const auto done = write<std::optional<bool>>(call, [=](Store& db) { return db.acknowledge(id, who, now); });
  if (!done) throw ApiError{http::status::not_found, "not_found", "no event with id " + call.path.at("id")};
  if (!*done) throw ApiError{http::status::conflict, "conflict", "event " + call.path.at("id") + " is already acknowledged"};
  return ok({{"id", id}, {"acked_by", who}, {"acked_ns", now}}, call);
}

}  // namespace

std::vector<Route> limitRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/events", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"events", toJson(call.db.listEvents(queryText(call, "device"), limit))}}, call);
       }},
      {V::get, "/api/v1/devices/{serial}/limits", Role::viewer, false, getLimits},
      {V::put, "/api/v1/devices/{serial}/limits", Role::operator_, false, putLimits},
      {V::delete_, "/api/v1/devices/{serial}/limits", Role::operator_, false, deleteLimits},
      {V::get, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::viewer, false, getLimits},
      {V::put, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::operator_, false, putLimits},
      {V::delete_, "/api/v1/tests/{id}/surfaces/{serial}/limits", Role::operator_, false, deleteLimits},
      {V::post, "/api/v1/events/{id}/ack", Role::operator_, false, acknowledgeEvent},
      {V::get, "/api/v1/audit", Role::viewer, false,
       [](Call& call) {
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"audit", rest::toJson(call.db.auditList(limit))}}, call);
       }},
  };
}

}  // namespace rams::server::rest
