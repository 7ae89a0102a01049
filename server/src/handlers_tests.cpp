// /api/v1/tests: list with filters, start (name, aircraft, operator, surfaces), read, stop and delete.
#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

std::vector<Route> testRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/tests", Role::viewer, false,
       [](Call& call) {
         store::TestFilter filter;
         filter.aircraft = queryText(call, "aircraft");
         filter.operator_name = queryText(call, "operator");
         filter.device = queryText(call, "device");
         filter.state = queryText(call, "state");
         if (filter.state && *filter.state != "running" && *filter.state != "stopped") {
           throw ApiError{http::status::bad_request, "bad_parameter", "state must be running or stopped"};
         }
         filter.from_ns = queryInteger(call, "from_ns", 0, std::numeric_limits<int64_t>::max());
         filter.to_ns = queryInteger(call, "to_ns", 0, std::numeric_limits<int64_t>::max());
         filter.limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         filter.offset = queryInteger(call, "offset", 0, 1'000'000'000).value_or(0);
         return ok({{"tests", toJson(call.db.listTests(filter))}}, call);
       }},
      {V::post, "/api/v1/tests", Role::operator_, false,
       [](Call& call) {
         json body = parseBody(call);
         json clean{{"name", textField(body, "name", true)},
                    {"aircraft", textField(body, "aircraft", false)},
                    {"operator", textField(body, "operator", false)},
                    {"notes", textField(body, "notes", false, 8192)},
                    {"surfaces", json::array()}};
         if (clean["name"].get<std::string>().empty()) throw ApiError{http::status::bad_request, "bad_body", "field 'name' must not be empty"};
         if (clean["operator"].get<std::string>().empty()) clean["operator"] = call.who.name;
         if (body.contains("start_ns")) {
           const json& start = body["start_ns"];
           const bool in_range = start.is_number_integer() &&
                                 (start.is_number_unsigned() ? start.get<uint64_t>() <= static_cast<uint64_t>(kMaxTimeNs)
                                                             : start.get<int64_t>() >= 0 && start.get<int64_t>() <= kMaxTimeNs);
           if (!in_range) {
             throw ApiError{http::status::bad_request, "bad_body",
                            "field 'start_ns' must be an integer in [0, " + std::to_string(kMaxTimeNs) + "] (UTC ns)"};
           }
           clean["start_ns"] = body["start_ns"];
         }
         if (body.contains("surfaces")) {
           if (!body["surfaces"].is_array() || body["surfaces"].size() > 256) {
             throw ApiError{http::status::bad_request, "bad_body", "field 'surfaces' must be an array of at most 256 entries"};
           }
           for (const auto& entry : body["surfaces"]) {
             json surface;
             if (entry.is_string()) {
               surface = {{"device", entry}, {"surface", ""}};
             } else if (entry.is_object()) {
               surface = {{"device", textField(entry, "device", true, 128)}, {"surface", textField(entry, "surface", false, 128)}};
             } else {
               throw ApiError{http::status::bad_request, "bad_body", "each entry of 'surfaces' must be a serial or {device, surface}"};
             }
             if (!pj::isValidName(surface["device"].get<std::string>())) {
               throw ApiError{http::status::bad_request, "bad_body",
                              "a device serial in 'surfaces' must be " + std::string(pj::kNameRule)};
             }
             clean["surfaces"].push_back(surface);
           }
         }
         const int64_t now = nowNs();
         const int64_t id = write<int64_t>(call, [=](Store& db) { return db.createTest(clean, now); });
         log(LogLevel::info, "test_started", {{"id", id}, {"name", clean["name"]}, {"by", call.who.name}});
         const auto test = call.db.test(id);
         return ok(test ? toJson(*test) : json{{"id", id}}, call, http::status::created);
       }},
      {V::get, "/api/v1/tests/{id}", Role::viewer, false, [](Call& call) { return ok(toJson(requireTest(call)), call); }},
      {V::delete_, "/api/v1/tests/{id}", Role::admin, false,
       [](Call& call) {
         const int64_t id = testIdFrom(call);
         requireTest(call);
         write<bool>(call, [=](Store& db) { return db.deleteTest(id); });
         log(LogLevel::info, "test_deleted", {{"id", id}, {"by", call.who.name}});
         return ok({{"deleted", id}}, call);
       }},
      {V::post, "/api/v1/tests/{id}/stop", Role::operator_, false,
       [](Call& call) {
         const int64_t id = testIdFrom(call);
         const TestRow test = requireTest(call);
         if (test.stop_ns) throw ApiError{http::status::conflict, "conflict", "test " + std::to_string(id) + " is already stopped"};
         const int64_t now = nowNs();
         write<bool>(call, [=](Store& db) { return db.stopTest(id, now); });
         return ok(toJson(call.db.test(id).value_or(test)), call);
       }},
  };
}

}  // namespace rams::server::rest
