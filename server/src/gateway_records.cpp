#include "gateway_records.hpp"

#include <optional>

#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server::records {

Writer::Job deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id) {
  nlohmann::json info{{"accel_chip_id", hello.accel_chip_id}, {"gyro_chip_id", hello.gyro_chip_id},
                      {"sample_rate_hz", hello.sample_rate_hz}, {"output_rate_hz", hello.output_rate_hz},
                      {"raw_streaming", hello.raw_streaming},
                      {"axis", hello.axis ? nlohmann::json(*hello.axis) : nlohmann::json()},
                      {"centre_mps2", hello.centre_mps2 ? nlohmann::json(*hello.centre_mps2) : nlohmann::json()},
                      {"zero_reference_mps2",
                       hello.zero_reference_mps2 ? nlohmann::json(*hello.zero_reference_mps2) : nlohmann::json()},
                      {"invert", hello.invert},
                      {"proposal_pending", hello.proposal_pending},
                      {"calibrating", hello.calibrating},
                      {"zero_source", pj::name(hello.zero_source)}};
  return {[hello, info, gateway = gateway_id](Store& db) {
            db.deviceHello(hello.device, hello.firmware_version, info, gateway, nowNs());
            db.followZero(hello.device, hello.zero_reference_mps2, pj::name(hello.zero_source), hello.t_ns);
            // The device is the truth about its proposal: one it no longer holds is gone (answered by the
            // field tool, expired while the link was down, lost in a restart).
            if (!hello.proposal_pending) db.clearProposal(hello.device);
          },
          nullptr};
}

Writer::Job calibration(const pj::CalibrationResult& result, const std::string& gateway_id) {
  const std::string state = pj::name(result.state);
  nlohmann::json record{{"ok", result.accepted}, {"reason", result.reason}, {"axis", result.axis},
                        {"centre_mps2", result.centre_mps2},
                        {"warnings", result.warnings},
                        {"weak", result.weak},
                        {"weak_reasons", result.weak_reasons},
                        {"advice", result.advice},
                        {"zero_action", pj::name(result.zero_action)},
                        // The one-number quality: predicted 1-sigma direction error of the axis, rad.
                        {"quality", result.quality.axis_sigma_rad},
                        {"quality_figures",
                         {{"plane_residual_mps2", result.quality.plane_residual_mps2},
                          {"spread_rad", result.quality.spread_rad},
                          {"axis_sigma_rad", result.quality.axis_sigma_rad},
                          {"elevation_rad", result.quality.elevation_rad},
                          {"gyro_axis_angle_rad", result.quality.gyro_axis_angle_rad},
                          {"positions_used", result.quality.positions_used}}}};
  return {[device = result.device, command_id = result.command_id, t = result.t_ns, record, gateway = gateway_id,
           state](Store& db) {
            std::optional<int64_t> id;
            std::string who = "gateway " + gateway + " (local)";
            if (!command_id.empty()) {
              try {
                id = std::stoll(command_id);
              } catch (const std::exception&) {
              }
            }
            if (id) {
              if (auto requester = db.commandRequester(*id)) who = *requester;
              else id.reset();
            }
            db.recordCalibration(device, id, who, state, record, t);
          },
          nullptr};
}

Writer::Job linkChanged(const pj::DeviceStatus& status) {
  const std::string kind = status.link == pj::LinkState::down ? "link_down" : "link_up";
  return {[device = status.device, kind, t = status.t_ns](Store& db) {
            db.insertEvent(device, kind, nlohmann::json::object(), t);
          },
          nullptr};
}

Writer::Job deviceEvent(const pj::Event& event) {
  nlohmann::json detail{{"code", event.code}, {"count", event.count}, {"message", event.message}};
  return {[device = event.device, kind = std::string(pj::name(event.kind)), detail, t = event.t_ns](Store& db) {
            db.insertEvent(device, kind, detail, t);
          },
          nullptr};
}

}  // namespace rams::server::records
