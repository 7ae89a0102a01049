// GET /metrics: the Prometheus text exposition of the server's counters and gauges (Metrics, the writer's
// statistics, admission, storage health, the live fan-out).
#pragma once
#include <string>

#include "context.hpp"

namespace rams::server {

std::string metricsText(Context& context);

}  // namespace rams::server
