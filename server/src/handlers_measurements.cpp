// GET .../measurements of a device or a test: each device's rows in the span, min/max per bucket when there are more
// than max_points (store::measurements).
#include "rest.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

namespace {

json seriesJson(Call& call, const std::vector<Segment>& segments, int64_t max_points) {
  json series = json::array();
  for (const auto& segment : segments) {
    json one = toJson(call.db.measurements(segment.device_id, segment.from_ns, segment.to_ns, max_points));
    one["device"] = segment.serial;
    series.push_back(std::move(one));
  }
  return series;
}

}  // namespace

std::vector<Route> measurementRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/devices/{serial}/measurements", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return ok({{"series", seriesJson(call, {{serial, id, window.from_ns, window.to_ns}}, maxPoints(call))}}, call);
       }},
      {V::get, "/api/v1/tests/{id}/measurements", Role::viewer, false,
       [](Call& call) {
         const TestRow test = requireTest(call);
         return ok({{"test", toJson(test)}, {"series", seriesJson(call, testSegments(call, test), maxPoints(call))}}, call);
       }},
  };
}

}  // namespace rams::server::rest
