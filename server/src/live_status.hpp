// What GET /api/v1/devices shows beside the stored row: the device as the connected gateways see it now
// (DeviceRegistry::liveStatus).
#pragma once
#include <cstdint>
#include <string>

#include "rams/proto/json/messages.hpp"

namespace rams::server {

struct LiveStatus {
  bool connected = false;  // a connected gateway holds the device (of this instance, or of another: cluster_link.hpp)
  proto::json::LinkState link = proto::json::LinkState::down;  // down unless connected
  bool known = false;      // the server has seen the device since it started (else only link and connected apply)
  std::string gateway_id;
  int64_t last_seen_ns = 0;
  int64_t last_t_ns = 0;
  double last_angle_rad = 0;
  bool stationary = false;
  proto::json::LinkStats link_stats;
};

}  // namespace rams::server
