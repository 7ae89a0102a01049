// Exports of a device or a test: CSV rows (csv_export.hpp), the JSON metadata sidecar (export_meta.hpp), and
// the signed links that let a browser download them without a token in the URL (auth.hpp).
#include <array>

#include "auth.hpp"
#include "csv_export.hpp"
#include "export_meta.hpp"
#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "url.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

namespace {

ApiResult exportJson(Call& call, const std::optional<TestRow>& test, const std::vector<Segment>& segments,
                     const Window& window) {
  std::vector<ExportSurface> surfaces;
  for (const auto& segment : segments) surfaces.push_back({segment.serial, segment.surface.empty() ? segment.serial : segment.surface});
  return ok(exportMetadata(call.db, test, surfaces, window.from_ns, window.to_ns), call);
}

}  // namespace

std::vector<Route> exportRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/devices/{serial}/export.csv", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return csvResult(call, {deviceSegment(call, serial, id, window)}, serial + ".csv");
       }},
      {V::get, "/api/v1/tests/{id}/export-link", Role::viewer, false,
       [](Call& call) {
         // from_ns, to_ns and device are checked here as the download will check them, and signed with the link.
         const TestRow test = requireTest(call);
         testWindow(call, test);
         const auto device = queryText(call, "device");
         if (device && !pj::isValidName(*device)) {
           throw ApiError{http::status::bad_request, "bad_parameter", "device must be " + std::string(pj::kNameRule)};
         }
         const std::array<std::string, 3> span = {queryText(call, "from_ns").value_or(""),
                                                   queryText(call, "to_ns").value_or(""), device.value_or("")};
         const int64_t expires_s = nowNs() / 1'000'000'000 + kExportLinkSeconds;
         std::string span_query;
         for (size_t i = 0; i < span.size(); ++i) {
           if (span[i].empty()) continue;
           (span_query += '&') += kSignedSpanKeys[i];  // appended, not "&" + std::string: GCC 12 -O3 -Wrestrict
           (span_query += '=') += percentEncode(span[i]);
         }
         auto link = [&](const std::string& kind) {
           const std::string path = "/api/v1/tests/" + call.path.at("id") + "/export." + kind;
           return path.substr(1) + "?expires=" + std::to_string(expires_s) + "&by=" + percentEncode(call.who.name) +
                  span_query + "&signature=" + exportSignature(path, expires_s, call.who.name, span);
         };
         return ok({{"url", link("csv")}, {"metadata_url", link("json")}, {"expires_ns", expires_s * 1'000'000'000}}, call);
       }},
      {V::get, "/api/v1/tests/{id}/export.csv", Role::viewer, false,
       [](Call& call) {
         const TestRow test = requireTest(call);
         return csvResult(call, testSegments(call, test), "test-" + call.path.at("id") + ".csv");
       }},
      {V::get, "/api/v1/tests/{id}/export.json", Role::viewer, false,
       [](Call& call) {
         const TestRow test = requireTest(call);
         return exportJson(call, test, testSegments(call, test), testWindow(call, test));
       }},
      {V::get, "/api/v1/devices/{serial}/export.json", Role::viewer, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         const int64_t id = requireDevice(call, serial);
         const Window window = deviceWindow(call);
         return exportJson(call, std::nullopt, {deviceSegment(call, serial, id, window)}, window);
       }},
  };
}

}  // namespace rams::server::rest
