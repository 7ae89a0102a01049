#include "rest.hpp"

#include <charconv>

#include "rams/server/log.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

Response jsonResponse(http::status status, const json& body, const Call& call) {
  Response response{status, call.request.version()};
  response.set(http::field::content_type, "application/json");
  response.set(http::field::cache_control, "no-store");
  response.keep_alive(call.request.keep_alive());
  response.body() = body.dump(-1, ' ', false, json::error_handler_t::replace);
  if (const size_t limit = call.context.config.max_response_bytes; response.body().size() > limit) {
    throw ApiError{http::status::bad_request, "too_large",
                   "the answer would be " + std::to_string(response.body().size()) + " bytes, over --max-response-bytes " +
                       std::to_string(limit) + ": ask for a shorter time range or fewer max_points"};
  }
  response.prepare_payload();
  return response;
}

ApiResult ok(const json& body, const Call& call, http::status status) {
  return {jsonResponse(status, body, call), nullptr};
}

int64_t parseInteger(const std::string& name, const std::string& text, int64_t minimum, int64_t maximum) {
  int64_t value = 0;
  const auto* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (text.empty() || ec != std::errc() || ptr != end || value < minimum || value > maximum) {
    throw ApiError{http::status::bad_request, "bad_parameter",
                   name + ": '" + text + "' is not an integer in [" + std::to_string(minimum) + ", " +
                       std::to_string(maximum) + "]"};
  }
  return value;
}

std::optional<int64_t> queryInteger(const Call& call, const std::string& name, int64_t minimum, int64_t maximum) {
  const auto it = call.query.find(name);
  if (it == call.query.end()) return std::nullopt;
  return parseInteger(name, it->second, minimum, maximum);
}

std::optional<std::string> queryText(const Call& call, const std::string& name) {
  const auto it = call.query.find(name);
  if (it == call.query.end()) return std::nullopt;
  if (it->second.size() > 256) throw ApiError{http::status::bad_request, "bad_parameter", name + " is too long"};
  return it->second;
}

json parseBody(const Call& call) {
  const json body = json::parse(call.request.body(), nullptr, false);
  if (body.is_discarded() || !body.is_object()) {
    throw ApiError{http::status::bad_request, "bad_body", "request body must be a JSON object"};
  }
  return body;
}

std::string textField(const json& body, const std::string& name, bool required, size_t max_length) {
  if (!body.contains(name)) {
    if (required) throw ApiError{http::status::bad_request, "bad_body", "field '" + name + "' is required"};
    return {};
  }
  if (!body[name].is_string()) throw ApiError{http::status::bad_request, "bad_body", "field '" + name + "' must be a string"};
  auto text = body[name].get<std::string>();
  if (text.size() > max_length) {
    throw ApiError{http::status::bad_request, "bad_body",
                   "field '" + name + "' is longer than " + std::to_string(max_length) + " bytes"};
  }
  return text;
}

int64_t testIdFrom(const Call& call) {
  return parseInteger("test id", call.path.at("id"), 1, std::numeric_limits<int64_t>::max());
}

TestRow requireTest(Call& call) {
  auto test = call.db.test(testIdFrom(call));
  if (!test) throw ApiError{http::status::not_found, "not_found", "no test with id " + call.path.at("id")};
  return *test;
}

std::optional<json> deviceDetail(Call& call, const std::string& serial) {
  const auto row = call.db.device(serial);
  if (!row) return std::nullopt;
  json out = toJson(*row);
  const auto calibrations = call.db.listCalibrations(serial, 1);
  out["last_calibration"] = calibrations.empty() ? json() : toJson(calibrations[0]);
  return out;
}

int64_t requireDevice(Call& call, const std::string& serial) {
  auto id = call.db.deviceId(serial);
  if (!id) throw ApiError{http::status::not_found, "not_found", "no device with serial '" + serial + "'"};
  return *id;
}

Window timeWindow(const Call& call, int64_t default_from, int64_t default_to) {
  const int64_t from = queryInteger(call, "from_ns", 0, kMaxTimeNs).value_or(default_from);
  const int64_t to = queryInteger(call, "to_ns", 0, kMaxTimeNs).value_or(default_to);
  if (to < from) throw ApiError{http::status::bad_request, "bad_parameter", "to_ns is before from_ns"};
  return {from, to};
}

Window testWindow(const Call& call, const TestRow& test) {
  return timeWindow(call, test.start_ns, test.stop_ns ? *test.stop_ns : nowNs());
}

Window deviceWindow(const Call& call) {
  const int64_t now = nowNs();
  return timeWindow(call, now - 3'600'000'000'000, now);
}

int64_t maxPoints(const Call& call) {
  return queryInteger(call, "max_points", 4, call.context.config.max_points).value_or(std::min<int64_t>(2000, call.context.config.max_points));
}

std::vector<Segment> testSegments(Call& call, const TestRow& test) {
  const Window window = testWindow(call, test);
  const auto only = queryText(call, "device");
  std::vector<Segment> segments;
  for (const auto& surface : test.surfaces) {
    const std::string& serial = surface.device;
    if (only && *only != serial) continue;
    const std::string& name = surface.surface;
    if (auto id = call.db.deviceId(serial)) segments.push_back({serial, *id, window.from_ns, window.to_ns, name});
  }
  if (only && segments.empty()) {
    throw ApiError{http::status::not_found, "not_found", "device '" + *only + "' is not a surface of this test"};
  }
  return segments;
}

Segment deviceSegment(Call& call, const std::string& serial, int64_t id, const Window& window) {
  const auto device = call.db.device(serial);
  return {serial, id, window.from_ns, window.to_ns, device ? device->name : ""};
}

}  // namespace rams::server::rest
