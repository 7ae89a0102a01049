// The JSON the REST API answers with, made from the store's typed rows and the hub's live status: the one place
// that names the fields of those answers (server/openapi.json documents them).
#pragma once
#include <nlohmann/json.hpp>

#include <vector>

#include "limits.hpp"
#include "live_status.hpp"
#include "rams/server/store.hpp"

namespace rams::server::rest {

nlohmann::json toJson(const DeviceRow& device);
nlohmann::json toJson(const LiveStatus& live);
nlohmann::json toJson(const CommandRow& command);
nlohmann::json toJson(const TestRow& test);
nlohmann::json toJson(const CalibrationRow& calibration);
nlohmann::json toJson(const EventRow& event);
nlohmann::json toJson(const TokenRow& token);
nlohmann::json toJson(const Series& series);
nlohmann::json toJson(const limits::StoredLimits& stored);
/// {"limits": ..|null, "scope": "test"|"device"|null}
nlohmann::json toJson(const limits::EffectiveLimits& effective);
nlohmann::json toJson(const limits::AuditRow& entry);

// A JSON array of the rows, in order.
template <class Row>
nlohmann::json toJson(const std::vector<Row>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& row : rows) out.push_back(toJson(row));
  return out;
}

}  // namespace rams::server::rest
