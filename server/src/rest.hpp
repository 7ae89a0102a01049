// What every REST handler file shares: the call a handler gets, the error it throws to answer 4xx/5xx, the route
// entry it registers, and the small readers of paths, queries and bodies that word every refusal the same way.
// The router (router.cpp) owns the table; each resource's handlers live in handlers_<resource>.cpp.
#pragma once
#include <functional>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "api.hpp"

namespace rams::server::rest {

using nlohmann::json;

// Thrown by a handler: answered as {code, message} with this status.
struct ApiError {
  http::status status;
  std::string code;
  std::string message;
};

struct Call {
  Context& context;
  const http::request<http::string_body>& request;
  Principal who;
  std::map<std::string, std::string> path;
  std::map<std::string, std::string> query;
  Store& db;  // this request's reader, leased for the handler's run
};

using Handler = std::function<ApiResult(Call&)>;

struct Route {
  http::verb method;
  std::string pattern;
  Role role;        // minimum role; viewer routes also accept anonymous when configured
  bool public_;     // no token needed at all (health, metrics)
  Handler handler;
};

// Each resource's routes (handlers_<resource>.cpp); the router joins them into one table.
std::vector<Route> healthRoutes();
std::vector<Route> deviceRoutes();
std::vector<Route> measurementRoutes();
std::vector<Route> commandRoutes();
std::vector<Route> testRoutes();
std::vector<Route> limitRoutes();
std::vector<Route> exportRoutes();

// ---- answers ----
// Refused (400 too_large) when the body would be over --max-response-bytes.
Response jsonResponse(http::status status, const json& body, const Call& call);
ApiResult ok(const json& body, const Call& call, http::status status = http::status::ok);

// ---- reading the request ----
int64_t parseInteger(const std::string& name, const std::string& text, int64_t minimum, int64_t maximum);
std::optional<int64_t> queryInteger(const Call& call, const std::string& name, int64_t minimum, int64_t maximum);
std::optional<std::string> queryText(const Call& call, const std::string& name);
json parseBody(const Call& call);
std::string textField(const json& body, const std::string& name, bool required, size_t max_length = 256);

// ---- what the path names ----
int64_t testIdFrom(const Call& call);
TestRow requireTest(Call& call);
// The device's id; 404 when the store has no such device.
int64_t requireDevice(Call& call, const std::string& serial);
// The device as its detail page shows it: the stored row and its newest calibration.
std::optional<json> deviceDetail(Call& call, const std::string& serial);

// Runs fn on the writer thread; a full or stalled writer answers 503.
template <class T>
T write(Call& call, std::function<T(Store&)> fn) {
  try {
    return call.context.writer.call<T>(std::move(fn));
  } catch (const WriterError& error) {
    throw ApiError{http::status::service_unavailable, "unavailable", error.what()};
  }
}

// ---- time spans and the rows in them ----
struct Window {
  int64_t from_ns, to_ns;
};
// Latest time a query or a test may name (year 2146): room to add spans without overflow.
inline constexpr int64_t kMaxTimeNs = std::numeric_limits<int64_t>::max() / 2;
Window timeWindow(const Call& call, int64_t default_from, int64_t default_to);
// The span asked of a test: from_ns/to_ns, by default its start and its stop (running: now).
Window testWindow(const Call& call, const TestRow& test);
// The span asked of a device: from_ns/to_ns, by default the last hour.
Window deviceWindow(const Call& call);
int64_t maxPoints(const Call& call);

// One device's rows in a span, as one series of an answer or one part of an export.
struct Segment {
  std::string serial;
  int64_t device_id;
  int64_t from_ns, to_ns;
  std::string surface = {};  // the test's name for it, else the device's name (empty: the serial)
};
// The test's surfaces in its span (query device: only that one, 404 when it is not a surface).
std::vector<Segment> testSegments(Call& call, const TestRow& test);
Segment deviceSegment(Call& call, const std::string& serial, int64_t id, const Window& window);

}  // namespace rams::server::rest
