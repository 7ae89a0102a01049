// The JSON the REST API answers with, made from the store's typed rows and the hub's live status: the one place
// that names the fields of those answers (server/openapi.json documents them).
#pragma once
#include <nlohmann/json.hpp>

#include "device_registry.hpp"
#include "rams/server/store.hpp"

namespace rams::server::rest {

nlohmann::json toJson(const DeviceRow& device);
nlohmann::json toJson(const LiveStatus& live);

}  // namespace rams::server::rest
