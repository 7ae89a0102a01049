// Which gateway is connected, which gateway holds and which owns each device, and each device's live status (link,
// firmware, axis, last sample, link statistics). Every change of a device's status goes to its browsers as a
// device_update through the live fan-out.
#pragma once
#include <array>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "live_fanout.hpp"
#include "live_status.hpp"
#include "rams/proto/json/messages.hpp"
#include "sessions.hpp"

namespace rams::server {

class DeviceRegistry {
 public:
  explicit DeviceRegistry(LiveFanout& live) : live_(live) {}

  // At start, from the store: the device's owner ("" when none), name, firmware, last_seen_ns and axis.
  void seed(const std::string& serial, const std::string& owner, const std::string& name, const std::string& firmware,
            int64_t last_seen_ns, const std::optional<std::array<double, 3>>& axis);

  // ---- gateways ----
  // Returns the connection this one replaces (a gateway that reconnects before its old connection timed out),
  // which the caller closes; null when none.
  std::shared_ptr<WebSocketPeer> gatewayConnected(const std::string& gateway_id, const std::shared_ptr<WebSocketPeer>& peer);
  // Only the gateway's current connection counts; its devices go down.
  void gatewayDisconnected(const std::string& gateway_id, const WebSocketPeer* peer);
  std::vector<std::shared_ptr<WebSocketPeer>> gateways();
  // The gateway holding the device and its connection: ("", null) when no connected gateway holds it.
  std::pair<std::string, std::shared_ptr<WebSocketPeer>> holder(const std::string& serial);
  // Sends to the gateway now holding the device, if any.
  void sendToHolder(const std::string& serial, const pj::Message& message);

  // ---- ownership ----
  // A gateway speaks for a device it owns: the first gateway to announce a device owns it, until an admin
  // releases it (releaseDevice; PATCH /api/v1/devices/{serial} {"gateway_id": ""}). Returns the owner when the
  // claim is refused, "" when granted.
  std::string claimDevice(const std::string& serial, const std::string& gateway_id);
  void releaseDevice(const std::string& serial);

  // ---- live status ----
  void deviceOnGateway(const std::string& serial, const std::string& gateway_id);
  void deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id);
  // Returns true when the reported link state changed (down after up, up after down, or the first report is
  // down): one link event per unplug and per replug, however often the gateway repeats its status.
  bool deviceStatus(const pj::DeviceStatus& status, const std::string& gateway_id);
  void deviceRenamed(const std::string& serial, const std::string& name);
  // An accepted calibration: the device now measures about this axis.
  void deviceCalibrated(const std::string& serial, const std::array<double, 3>& axis);
  // The newest sample of an accepted batch (no device_update: the live samples show it).
  void sampleSeen(const std::string& serial, int64_t t_ns, double angle_rad, bool stationary);
  LiveStatus liveStatus(const std::string& serial);
  // The current device_update of each device named ("*": every device known), for a fresh subscriber.
  std::vector<pj::DeviceUpdate> snapshot(const std::vector<std::string>& devices);

  // ---- other instances (cluster_link.hpp) ----
  // Called, outside the lock, with the new status of a device this instance's gateways hold, or have just lost:
  // what other instances show of it. Set once, before any gateway connects.
  void onHeldChange(std::function<void(const pj::DeviceUpdate&)> observer) { held_observer_ = std::move(observer); }
  // The status of every device a gateway of this instance holds now.
  std::vector<pj::DeviceUpdate> heldUpdates();
  // Another instance's gateway holds the device (link up), until expires unless refreshed, or no longer does
  // (link down). A device one of this instance's gateways holds keeps its local status.
  void remoteUpdate(const pj::DeviceUpdate& update, const std::string& instance, std::chrono::steady_clock::time_point expires);
  // The instance whose gateway holds the device, "" when none does (or one of ours does).
  std::string remoteHolder(const std::string& serial);
  // Devices held elsewhere whose presence was not refreshed in time go down; returns how many.
  size_t expireRemote(std::chrono::steady_clock::time_point now);

 private:
  struct Device {
    pj::DeviceUpdate update;
    pj::LinkStats stats;
    double last_angle_rad = 0;
    int64_t last_t_ns = 0;
    bool stationary = false;
    std::optional<pj::LinkState> reported_link;  // as the gateway last reported it (not our view of the gateway)
  };

  Device& device(const std::string& serial);  // mutex_ held
  // Sends the device's update to its browsers and, when the device is held here (or lost: just released by a
  // gateway of this instance), to the held-change observer. mutex_ must NOT be held.
  enum class Announce { if_held, lost, never };
  void push(const std::string& serial, Announce announce = Announce::if_held);

  LiveFanout& live_;
  std::mutex mutex_;
  std::map<std::string, std::weak_ptr<WebSocketPeer>> gateways_;
  std::map<std::string, std::string> device_gateway_;
  std::map<std::string, std::string> device_owner_;  // serial -> owning gateway id (devices.gateway_id at start)
  std::map<std::string, Device> devices_;
  struct Remote {
    std::string instance;
    std::chrono::steady_clock::time_point expires;
  };
  std::map<std::string, Remote> remote_;  // devices another instance's gateways hold (serial -> that instance)
  std::function<void(const pj::DeviceUpdate&)> held_observer_;
};

}  // namespace rams::server
