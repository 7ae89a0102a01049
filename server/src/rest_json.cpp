#include "rest_json.hpp"

namespace rams::server::rest {

using nlohmann::json;

json toJson(const DeviceRow& d) {
  return {{"serial", d.serial},
          {"name", d.name},
          {"firmware", d.firmware},
          {"info", d.info},
          {"gateway_id", d.gateway_id},
          {"first_seen_ns", d.first_seen_ns},
          {"last_seen_ns", d.last_seen_ns},
          {"last_batch_seq", d.last_batch_seq},
          {"positive_direction", d.positive_direction},
          {"zero", d.zero},
          {"proposal", d.proposal},
          {"invert", d.invert}};
}

json toJson(const LiveStatus& live) {
  if (!live.known) return {{"link", "down"}, {"connected", false}};
  const auto& s = live.link_stats;
  return {{"link", pj::name(live.link)},
          {"connected", live.connected},
          {"gateway_id", live.gateway_id},
          {"last_seen_ns", live.last_seen_ns},
          {"last_t_ns", live.last_t_ns},
          {"last_angle_rad", live.last_angle_rad},
          {"stationary", live.stationary},
          {"link_stats",
           {{"frames", s.frames}, {"crc_errors", s.crc_errors}, {"oversize", s.oversize},
            {"unknown_type", s.unknown_type}, {"malformed", s.malformed}, {"bad_version", s.bad_version},
            {"cobs_errors", s.cobs_errors}, {"runts", s.runts}, {"dropped_bytes", s.dropped_bytes}}}};
}

}  // namespace rams::server::rest
