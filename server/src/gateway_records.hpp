// What the store keeps of the gateway messages other than batches: a device's description from its hello, a
// calibration result (who asked for it comes from the command), link changes and device events. Each is one writer
// job; the gateway session (gateway_session.hpp) hands them to the writer in the order they arrived.
#pragma once
#include <string>

#include "rams/proto/json/messages.hpp"
#include "rams/server/writer.hpp"

namespace rams::server::records {

namespace pj = rams::proto::json;

Writer::Job deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id);
// gateway_id answers "triggered by" when no server command asked for the calibration (the field tool did).
Writer::Job calibration(const pj::CalibrationResult& result, const std::string& gateway_id);
// A link_down or link_up event of the device (DeviceRegistry::deviceStatus says when the link changed).
Writer::Job linkChanged(const pj::DeviceStatus& status);
Writer::Job deviceEvent(const pj::Event& event);

}  // namespace rams::server::records
