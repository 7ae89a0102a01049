// GET /healthz (storage state, no token), GET /metrics (any token) and GET /api/v1/session (who the token is).
#include "metrics_text.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

std::vector<Route> healthRoutes() {
  using V = http::verb;
  return {
      {V::get, "/healthz", Role::viewer, true,
       [](Call& call) {
         std::string unreachable;
         try {
           call.db.ping();
         } catch (const std::exception& error) {
           if (!databaseUnreachable(error)) throw;
           unreachable = error.what();
         }
         auto& storage = call.context.storage;
         const bool failing = storage.failing() || storage.belowReserve() || !unreachable.empty();
         json health{{"status", failing ? "degraded" : "ok"}, {"schema_version", kSchemaVersion}, {"time_ns", nowNs()},
                     {"storage", failing ? "failing" : "ok"}, {"disk_free_bytes", storage.freeBytes()},
                     {"disk_reserve_bytes", call.context.config.disk_reserve_bytes}};
         if (!unreachable.empty()) health["storage_error"] = std::string(kDatabaseUnreachable) + unreachable;
         else if (storage.failing()) health["storage_error"] = storage.reason();
         else if (storage.belowReserve()) health["storage_error"] = "free disk space below the reserve: new batches refused";
         return ok(health, call);
       }},
      {V::get, "/metrics", Role::viewer, false,
       [](Call& call) {
         Response response{http::status::ok, call.request.version()};
         response.set(http::field::content_type, "text/plain; version=0.0.4");
         response.keep_alive(call.request.keep_alive());
         response.body() = metricsText(call.context);
         response.prepare_payload();
         return ApiResult{std::move(response), nullptr};
       }},
      {V::get, "/api/v1/session", Role::viewer, false,
       [](Call& call) {
         return ok({{"name", call.who.name}, {"role", roleName(call.who.role)},
                    {"anonymous_view", call.context.config.anonymous_viewer}}, call);
       }},
  };
}

}  // namespace rams::server::rest
