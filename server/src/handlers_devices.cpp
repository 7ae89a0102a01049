// /api/v1/devices: the list with live status, one device, rename and positive direction, release of its owning
// gateway, and its calibration history.
#include "hub.hpp"
#include "rams/server/log.hpp"
#include "rest.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server::rest {

namespace pj = rams::proto::json;

namespace {

// What a positive angle means on this surface, in the operator's words ("trailing edge down"): shown next to
// every reading, so it must be plain printable text.
std::string positiveDirection(const json& body) {
  std::string label = textField(body, "positive_direction", true, 64);
  for (const unsigned char c : label) {
    if (c < 0x20 || c == 0x7F) {
      throw ApiError{http::status::bad_request, "bad_body", "field 'positive_direction' must not contain control characters"};
    }
  }
  const auto first = label.find_first_not_of(' ');
  label = first == std::string::npos ? std::string() : label.substr(first, label.find_last_not_of(' ') - first + 1);
  return label;
}

}  // namespace

std::vector<Route> deviceRoutes() {
  using V = http::verb;
  return {
      {V::get, "/api/v1/devices", Role::viewer, false,
       [](Call& call) {
         json devices = json::array();
         for (const auto& device : call.db.listDevices()) {
           devices.push_back(rest::toJson(device));
           devices.back()["live"] = rest::toJson(call.context.hub->devices.liveStatus(device.serial));
         }
         return ok({{"devices", devices}}, call);
       }},
      {V::get, "/api/v1/devices/{serial}", Role::viewer, false,
       [](Call& call) {
         auto device = deviceDetail(call, call.path.at("serial"));
         if (!device) throw ApiError{http::status::not_found, "not_found", "no device with serial '" + call.path.at("serial") + "'"};
         (*device)["live"] = rest::toJson(call.context.hub->devices.liveStatus(call.path.at("serial")));
         return ok(*device, call);
       }},
      {V::patch, "/api/v1/devices/{serial}", Role::operator_, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         requireDevice(call, serial);
         const json body = parseBody(call);
         if (!body.contains("name") && !body.contains("positive_direction")) {
           throw ApiError{http::status::bad_request, "bad_body", "give 'name' and/or 'positive_direction'"};
         }
         if (body.contains("positive_direction")) {
           const std::string label = positiveDirection(body);
           write<bool>(call, [=](Store& db) { return db.setPositiveDirection(serial, label); });
         }
         if (body.contains("name")) {
           const std::string name = textField(body, "name", true, 128);
           write<bool>(call, [=](Store& db) { return db.renameDevice(serial, name); });
           call.context.hub->devices.deviceRenamed(serial, name);
         }
         return ok(deviceDetail(call, serial).value_or(json::object()), call);
       }},
      {V::post, "/api/v1/devices/{serial}/release", Role::admin, false,
       [](Call& call) {
         const std::string serial = call.path.at("serial");
         requireDevice(call, serial);
         write<bool>(call, [=](Store& db) { return db.releaseDevice(serial); });
         call.context.hub->devices.releaseDevice(serial);
         log(LogLevel::info, "device_released", {{"device", serial}, {"by", call.who.name}});
         return ok(deviceDetail(call, serial).value_or(json::object()), call);
       }},
      {V::get, "/api/v1/devices/{serial}/calibrations", Role::viewer, false,
       [](Call& call) {
         requireDevice(call, call.path.at("serial"));
         const int64_t limit = queryInteger(call, "limit", 1, 1000).value_or(100);
         return ok({{"calibrations", toJson(call.db.listCalibrations(call.path.at("serial"), limit))}}, call);
       }},
  };
}

}  // namespace rams::server::rest
