// The REST router: one table of every route (each resource's handlers in handlers_<resource>.cpp), matched by
// method and path pattern, then the checks every route shares (serial rule, token, role) and the one translation
// of a handler's exception into a JSON error answer.
#include <map>
#include <vector>

#include "rams/proto/json/names.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"

namespace rams::server {

namespace pj = rams::proto::json;
using nlohmann::json;
using rest::ApiError;
using rest::Call;
using rest::Route;

namespace {

// The one route that needs a token even when anonymous viewing is on.
constexpr std::string_view kTokenOnlyRoute = "/metrics";

const std::vector<Route>& routeTable() {
  static const std::vector<Route> table = [] {
    std::vector<Route> routes;
    for (const auto& part : {rest::healthRoutes, rest::deviceRoutes, rest::measurementRoutes, rest::commandRoutes,
                             rest::testRoutes, rest::limitRoutes, rest::exportRoutes}) {
      for (auto& route : part()) routes.push_back(std::move(route));
    }
    return routes;
  }();
  return table;
}

bool matchRoute(const std::string& pattern, const std::string& path, std::map<std::string, std::string>& params) {
  params.clear();
  size_t p = 0, q = 0;
  while (p < pattern.size() && q <= path.size()) {
    if (pattern[p] == '{') {
      const size_t close = pattern.find('}', p);
      const size_t end = path.find('/', q);
      const std::string value = path.substr(q, end == std::string::npos ? std::string::npos : end - q);
      if (value.empty()) return false;
      params[pattern.substr(p + 1, close - p - 1)] = value;
      p = close + 1;
      q = end == std::string::npos ? path.size() : end;
      continue;
    }
    if (q >= path.size() || pattern[p] != path[q]) return false;
    ++p;
    ++q;
  }
  return p == pattern.size() && q == path.size();
}

}  // namespace

Response errorResponse(http::status status, const std::string& code, const std::string& message, unsigned version,
                       bool keep_alive) {
  Response response{status, version};
  response.set(http::field::content_type, "application/json");
  response.keep_alive(keep_alive);
  response.body() = json{{"code", code}, {"message", message}}.dump(-1, ' ', false, json::error_handler_t::replace);
  response.prepare_payload();
  return response;
}

std::vector<std::pair<std::string, std::string>> httpRoutes() {
  std::vector<std::pair<std::string, std::string>> out;
  for (const auto& route : routeTable()) out.emplace_back(std::string(http::to_string(route.method)), route.pattern);
  return out;
}

ApiResult Api::handle(const http::request<http::string_body>& request) {
  const unsigned version = request.version();
  const bool keep_alive = request.keep_alive();
  std::string path;
  std::vector<std::pair<std::string, std::string>> query_list;
  if (!splitTarget(request.target(), path, query_list)) {
    return {errorResponse(http::status::bad_request, "bad_target", "the request target is malformed", version, keep_alive), nullptr};
  }
  std::map<std::string, std::string> params;
  const Route* route = nullptr;
  bool path_known = false;
  for (const auto& candidate : routeTable()) {
    if (!matchRoute(candidate.pattern, path, params)) continue;
    path_known = true;
    if (candidate.method == request.method()) {
      route = &candidate;
      break;
    }
  }
  if (!route) {
    if (path_known) {
      return {errorResponse(http::status::method_not_allowed, "method_not_allowed",
                            std::string(request.method_string()) + " is not allowed on " + path, version, keep_alive),
              nullptr};
    }
    return {errorResponse(http::status::not_found, "no_route", "no API route " + path, version, keep_alive), nullptr};
  }
  matchRoute(route->pattern, path, params);
  // The same rule as at the wire: a serial that cannot have been stored is refused before any lookup.
  if (const auto serial = params.find("serial"); serial != params.end() && !pj::isValidName(serial->second)) {
    return {errorResponse(http::status::bad_request, "bad_serial",
                          "device serial in the path must be " + std::string(pj::kNameRule), version, keep_alive),
            nullptr};
  }
  try {
    Principal who{"anonymous", Role::viewer};
    if (!route->public_) {
      auto principal = authenticate(request);
      if (!principal) {
        return {errorResponse(http::status::unauthorized, "unauthorized", "a valid API token is required", version, keep_alive), nullptr};
      }
      if (!roleAllows(principal->role, route->role)) {
        return {errorResponse(http::status::forbidden, "forbidden",
                              "this needs the " + roleName(route->role) + " role; the token has " + roleName(principal->role),
                              version, keep_alive),
                nullptr};
      }
      if (principal->anonymous && route->pattern == kTokenOnlyRoute) {
        return {errorResponse(http::status::unauthorized, "unauthorized", "/metrics needs a token (any role)", version, keep_alive),
                nullptr};
      }
      who = *principal;
    }
    auto lease = context_.readers.acquire();
    Call call{context_, request, who, params, {}, lease.db()};
    for (auto& [key, value] : query_list) call.query[key] = value;
    return route->handler(call);
  } catch (const ApiError& error) {
    return {errorResponse(error.status, error.code, error.message, version, keep_alive), nullptr};
  } catch (const WriterError& error) {
    return {errorResponse(http::status::service_unavailable, "unavailable", error.what(), version, keep_alive), nullptr};
  } catch (const std::exception& error) {
    if (databaseUnreachable(error)) {
      // The store logs the lost connection and each attempt to open it again; a request adds nothing to that.
      return {errorResponse(http::status::service_unavailable, "unavailable",
                            std::string(kDatabaseUnreachable) + error.what(), version, keep_alive),
              nullptr};
    }
    if (!queryTimedOut(error)) {
      log(LogLevel::error, "api_internal_error", {{"path", path}, {"reason", error.what()}});
      return {errorResponse(http::status::internal_server_error, "internal", "internal error; see the server log", version, keep_alive), nullptr};
    }
    log(LogLevel::warn, "query_timed_out", {{"path", path}, {"limit_ms", context_.config.query_timeout_ms}});
    return {errorResponse(http::status::service_unavailable, "unavailable",
                          "the query ran over --query-timeout-ms " + std::to_string(context_.config.query_timeout_ms) +
                              ": ask for a shorter time range",
                          version, keep_alive),
            nullptr};
  }
}

}  // namespace rams::server
