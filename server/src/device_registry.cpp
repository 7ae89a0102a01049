#include "device_registry.hpp"

#include <algorithm>

#include "rams/proto/json/codec.hpp"

namespace rams::server {

DeviceRegistry::Device& DeviceRegistry::device(const std::string& serial) {
  auto [it, inserted] = devices_.try_emplace(serial);
  if (inserted) it->second.update.device = serial;
  return it->second;
}

void DeviceRegistry::seed(const std::string& serial, const std::string& owner, const std::string& name,
                          const std::string& firmware, int64_t last_seen_ns,
                          const std::optional<std::array<double, 3>>& axis) {
  std::lock_guard lock(mutex_);
  if (!owner.empty()) device_owner_[serial] = owner;
  auto& live = device(serial);
  live.update.name = name;
  live.update.firmware_version = firmware;
  live.update.last_seen_ns = last_seen_ns;
  if (axis) live.update.axis = *axis;
}

std::shared_ptr<WebSocketPeer> DeviceRegistry::gatewayConnected(const std::string& gateway_id,
                                                                const std::shared_ptr<WebSocketPeer>& peer) {
  std::lock_guard lock(mutex_);
  auto previous = gateways_[gateway_id].lock();
  gateways_[gateway_id] = peer;
  return previous != peer ? previous : nullptr;
}

void DeviceRegistry::gatewayDisconnected(const std::string& gateway_id, const WebSocketPeer* peer) {
  std::vector<std::string> lost;
  {
    std::lock_guard lock(mutex_);
    auto it = gateways_.find(gateway_id);
    if (it == gateways_.end() || (it->second.lock().get() != peer && !it->second.expired())) return;
    gateways_.erase(it);
    for (auto& [serial, gateway] : device_gateway_) {
      if (gateway == gateway_id) {
        lost.push_back(serial);
        auto& live = device(serial);
        live.update.link = pj::LinkState::down;
        live.update.gateway_id.clear();
      }
    }
    for (const auto& serial : lost) device_gateway_.erase(serial);
  }
  for (const auto& serial : lost) push(serial, Announce::lost);
}

std::vector<std::shared_ptr<WebSocketPeer>> DeviceRegistry::gateways() {
  std::lock_guard lock(mutex_);
  std::vector<std::shared_ptr<WebSocketPeer>> out;
  for (auto& [id, gateway] : gateways_) {
    if (auto peer = gateway.lock()) out.push_back(std::move(peer));
  }
  return out;
}

std::pair<std::string, std::shared_ptr<WebSocketPeer>> DeviceRegistry::holder(const std::string& serial) {
  std::lock_guard lock(mutex_);
  const auto held = device_gateway_.find(serial);
  if (held == device_gateway_.end()) return {};
  const auto it = gateways_.find(held->second);
  auto peer = it != gateways_.end() ? it->second.lock() : nullptr;
  if (!peer) return {};
  return {held->second, std::move(peer)};
}

void DeviceRegistry::sendToHolder(const std::string& serial, const pj::Message& message) {
  if (auto [gateway, peer] = holder(serial); peer) {
    peer->send(std::make_shared<const std::string>(pj::serialize(message)), false);
  }
}

std::string DeviceRegistry::claimDevice(const std::string& serial, const std::string& gateway_id) {
  std::lock_guard lock(mutex_);
  auto& owner = device_owner_[serial];
  if (owner.empty()) owner = gateway_id;
  return owner == gateway_id ? "" : owner;
}

void DeviceRegistry::releaseDevice(const std::string& serial) {
  std::lock_guard lock(mutex_);
  device_owner_.erase(serial);
}

void DeviceRegistry::deviceOnGateway(const std::string& serial, const std::string& gateway_id) {
  bool changed = false;
  {
    std::lock_guard lock(mutex_);
    auto& holder = device_gateway_[serial];
    if (holder != gateway_id) {
      holder = gateway_id;
      auto& live = device(serial);
      live.update.gateway_id = gateway_id;
      live.update.link = pj::LinkState::up;
      changed = true;
    }
  }
  if (changed) push(serial);
}

void DeviceRegistry::deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id) {
  {
    std::lock_guard lock(mutex_);
    device_gateway_[hello.device] = gateway_id;
    auto& live = device(hello.device);
    live.update.gateway_id = gateway_id;
    live.update.link = pj::LinkState::up;
    live.update.firmware_version = hello.firmware_version;
    live.update.axis = hello.axis;
    live.update.last_seen_ns = std::max(live.update.last_seen_ns, hello.t_ns);
  }
  push(hello.device);
}

bool DeviceRegistry::deviceStatus(const pj::DeviceStatus& status, const std::string& gateway_id) {
  bool changed = false;
  {
    std::lock_guard lock(mutex_);
    device_gateway_[status.device] = gateway_id;
    auto& live = device(status.device);
    live.update.gateway_id = gateway_id;
    live.update.link = status.link;
    live.stats = status.stats;
    changed = live.reported_link ? *live.reported_link != status.link : status.link == pj::LinkState::down;
    live.reported_link = status.link;
  }
  push(status.device);
  return changed;
}

void DeviceRegistry::deviceRenamed(const std::string& serial, const std::string& name) {
  {
    std::lock_guard lock(mutex_);
    device(serial).update.name = name;
  }
  push(serial);
}

void DeviceRegistry::deviceCalibrated(const std::string& serial, const std::array<double, 3>& axis) {
  {
    std::lock_guard lock(mutex_);
    device(serial).update.axis = axis;
  }
  push(serial);
}

void DeviceRegistry::sampleSeen(const std::string& serial, int64_t t_ns, double angle_rad, bool stationary) {
  std::lock_guard lock(mutex_);
  auto& live = device(serial);
  live.last_angle_rad = angle_rad;
  live.last_t_ns = t_ns;
  live.stationary = stationary;
  live.update.last_seen_ns = std::max(live.update.last_seen_ns, t_ns);
}

void DeviceRegistry::push(const std::string& serial, Announce announce) {
  pj::DeviceUpdate update;
  bool held = false;
  {
    std::lock_guard lock(mutex_);
    update = device(serial).update;
    held = device_gateway_.contains(serial);
  }
  live_.publish(serial, update, false);
  const bool tell = announce == Announce::lost || (announce == Announce::if_held && held);
  if (tell && held_observer_) held_observer_(update);
}

std::vector<pj::DeviceUpdate> DeviceRegistry::heldUpdates() {
  std::lock_guard lock(mutex_);
  std::vector<pj::DeviceUpdate> out;
  for (const auto& [serial, gateway] : device_gateway_) out.push_back(device(serial).update);
  return out;
}

void DeviceRegistry::remoteUpdate(const pj::DeviceUpdate& update, const std::string& instance,
                                  std::chrono::steady_clock::time_point expires) {
  {
    std::lock_guard lock(mutex_);
    if (device_gateway_.contains(update.device)) return;  // one of our gateways holds it: ours is the news
    const auto remote = remote_.find(update.device);
    if (update.link == pj::LinkState::down) {
      // Only the instance that held it may take it down (another may have it by now).
      if (remote == remote_.end() || remote->second.instance != instance) return;
      remote_.erase(remote);
    } else {
      remote_[update.device] = {instance, expires};
    }
    auto& live = device(update.device);
    pj::DeviceUpdate next = update;
    next.last_seen_ns = std::max(next.last_seen_ns, live.update.last_seen_ns);
    if (next == live.update) return;  // a refresh: the browsers have it
    live.update = std::move(next);
  }
  push(update.device, Announce::never);
}

std::string DeviceRegistry::remoteHolder(const std::string& serial) {
  std::lock_guard lock(mutex_);
  if (device_gateway_.contains(serial)) return "";
  const auto it = remote_.find(serial);
  return it == remote_.end() ? "" : it->second.instance;
}

size_t DeviceRegistry::expireRemote(std::chrono::steady_clock::time_point now) {
  std::vector<std::string> expired;
  {
    std::lock_guard lock(mutex_);
    for (auto it = remote_.begin(); it != remote_.end();) {
      if (it->second.expires > now) {
        ++it;
        continue;
      }
      if (device_gateway_.contains(it->first)) {  // came over to one of our gateways meanwhile
        it = remote_.erase(it);
        continue;
      }
      auto& live = device(it->first);
      live.update.link = pj::LinkState::down;
      live.update.gateway_id.clear();
      expired.push_back(it->first);
      it = remote_.erase(it);
    }
  }
  for (const auto& serial : expired) push(serial, Announce::never);
  return expired.size();
}

LiveStatus DeviceRegistry::liveStatus(const std::string& serial) {
  std::lock_guard lock(mutex_);
  LiveStatus out;
  const auto it = devices_.find(serial);
  if (it == devices_.end()) return out;
  const auto& live = it->second;
  out.known = true;
  out.connected = device_gateway_.count(serial) != 0 || remote_.count(serial) != 0;
  out.link = out.connected ? live.update.link : pj::LinkState::down;
  out.gateway_id = live.update.gateway_id;
  out.last_seen_ns = live.update.last_seen_ns;
  out.last_t_ns = live.last_t_ns;
  out.last_angle_rad = live.last_angle_rad;
  out.stationary = live.stationary;
  out.link_stats = live.stats;
  return out;
}

std::vector<pj::DeviceUpdate> DeviceRegistry::snapshot(const std::vector<std::string>& devices) {
  std::lock_guard lock(mutex_);
  std::vector<pj::DeviceUpdate> out;
  for (const auto& name : devices) {
    if (name == "*") {
      for (const auto& [serial, live] : devices_) out.push_back(live.update);
    } else if (const auto found = devices_.find(name); found != devices_.end()) {
      out.push_back(found->second.update);
    }
  }
  return out;
}

}  // namespace rams::server
