#include "hub.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"

namespace rams::server {

Hub::Hub(Context& context) : context_(context), live_tick_(context.io) {
  auto lease = context_.readers.acquire();
  for (const auto& [serial, seq] : store::committedSequences(lease.db())) {
    const uint64_t value = seq > 0 ? static_cast<uint64_t>(seq) : 0;
    sequences_[serial] = SequenceState{value, value};
  }
  for (const auto& device : store::listDevices(lease.db())) {
    if (const auto owner = device["gateway_id"].get<std::string>(); !owner.empty()) {
      device_owner_[device["serial"].get<std::string>()] = owner;
    }
    auto& live = liveDevice(device["serial"].get<std::string>());
    live.update.name = device["name"].get<std::string>();
    live.update.firmware_version = device["firmware"].get<std::string>();
    live.update.last_seen_ns = device["last_seen_ns"].get<int64_t>();
    const auto& info = device["info"];
    const auto axis = info.is_object() ? info.value("axis", nlohmann::json()) : nlohmann::json();
    if (axis.is_array() && axis.size() == 3 && axis[0].is_number() && axis[1].is_number() && axis[2].is_number()) {
      live.update.axis = std::array<double, 3>{axis[0].get<double>(), axis[1].get<double>(), axis[2].get<double>()};
    }
  }
}

Hub::LiveDevice& Hub::liveDevice(const std::string& serial) {
  auto [it, inserted] = devices_.try_emplace(serial);
  if (inserted) it->second.update.device = serial;
  return it->second;
}

void Hub::gatewayConnected(const std::string& gateway_id, const std::shared_ptr<WebSocketPeer>& peer) {
  std::shared_ptr<WebSocketPeer> previous;
  {
    std::lock_guard lock(mutex_);
    previous = gateways_[gateway_id].lock();
    gateways_[gateway_id] = peer;
  }
  // A gateway that reconnects before its old connection timed out: the new connection wins.
  if (previous && previous != peer) previous->closeGoingAway();
}

void Hub::gatewayDisconnected(const std::string& gateway_id, const WebSocketPeer* peer) {
  std::vector<std::string> lost;
  {
    std::lock_guard lock(mutex_);
    auto it = gateways_.find(gateway_id);
    if (it == gateways_.end() || (it->second.lock().get() != peer && !it->second.expired())) return;
    gateways_.erase(it);
    for (auto& [serial, gateway] : device_gateway_) {
      if (gateway == gateway_id) {
        lost.push_back(serial);
        auto& live = liveDevice(serial);
        live.update.link = pj::LinkState::down;
        live.update.gateway_id.clear();
      }
    }
    for (const auto& serial : lost) device_gateway_.erase(serial);
  }
  for (const auto& serial : lost) pushDeviceUpdate(serial);
}

std::string Hub::claimDevice(const std::string& serial, const std::string& gateway_id) {
  std::lock_guard lock(mutex_);
  auto& owner = device_owner_[serial];
  if (owner.empty()) owner = gateway_id;
  return owner == gateway_id ? "" : owner;
}

void Hub::releaseDevice(const std::string& serial) {
  std::lock_guard lock(mutex_);
  device_owner_.erase(serial);
}

void Hub::deviceOnGateway(const std::string& serial, const std::string& gateway_id) {
  bool changed = false;
  {
    std::lock_guard lock(mutex_);
    auto& holder = device_gateway_[serial];
    if (holder != gateway_id) {
      holder = gateway_id;
      auto& live = liveDevice(serial);
      live.update.gateway_id = gateway_id;
      live.update.link = pj::LinkState::up;
      changed = true;
    }
  }
  if (changed) pushDeviceUpdate(serial);
}

void Hub::deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id) {
  {
    std::lock_guard lock(mutex_);
    device_gateway_[hello.device] = gateway_id;
    auto& live = liveDevice(hello.device);
    live.update.gateway_id = gateway_id;
    live.update.link = pj::LinkState::up;
    live.update.firmware_version = hello.firmware_version;
    live.update.axis = hello.axis;
    live.update.last_seen_ns = std::max(live.update.last_seen_ns, hello.t_ns);
  }
  pushDeviceUpdate(hello.device);
}

bool Hub::deviceStatus(const pj::DeviceStatus& status, const std::string& gateway_id) {
  bool changed = false;
  {
    std::lock_guard lock(mutex_);
    device_gateway_[status.device] = gateway_id;
    auto& live = liveDevice(status.device);
    live.update.gateway_id = gateway_id;
    live.update.link = status.link;
    live.stats = status.stats;
    changed = live.reported_link ? *live.reported_link != status.link : status.link == pj::LinkState::down;
    live.reported_link = status.link;
  }
  pushDeviceUpdate(status.device);
  return changed;
}

void Hub::deviceRenamed(const std::string& serial, const std::string& name) {
  {
    std::lock_guard lock(mutex_);
    liveDevice(serial).update.name = name;
  }
  pushDeviceUpdate(serial);
}

void Hub::deviceCalibrated(const std::string& serial, const std::array<double, 3>& axis) {
  {
    std::lock_guard lock(mutex_);
    liveDevice(serial).update.axis = axis;
  }
  pushDeviceUpdate(serial);
}

void Hub::pushDeviceUpdate(const std::string& serial) {
  pj::DeviceUpdate update;
  {
    std::lock_guard lock(mutex_);
    update = liveDevice(serial).update;
  }
  publish(serial, update, false);
}

nlohmann::json Hub::liveStatus(const std::string& serial) {
  std::lock_guard lock(mutex_);
  const auto it = devices_.find(serial);
  if (it == devices_.end()) return {{"link", "down"}, {"connected", false}};
  const auto& live = it->second;
  const bool connected = device_gateway_.count(serial) != 0;
  return {{"link", connected ? pj::name(live.update.link) : "down"},
          {"connected", connected},
          {"gateway_id", live.update.gateway_id},
          {"last_seen_ns", live.update.last_seen_ns},
          {"last_t_ns", live.last_t_ns},
          {"last_angle_rad", live.last_angle_rad},
          {"stationary", live.stationary},
          {"link_stats",
           {{"frames", live.stats.frames}, {"crc_errors", live.stats.crc_errors}, {"oversize", live.stats.oversize},
            {"unknown_type", live.stats.unknown_type}, {"malformed", live.stats.malformed},
            {"bad_version", live.stats.bad_version}, {"cobs_errors", live.stats.cobs_errors},
            {"runts", live.stats.runts}, {"dropped_bytes", live.stats.dropped_bytes}}}};
}

std::vector<pj::CommittedSeq> Hub::committedFor(const std::string& gateway_id) {
  // The gateway learns what the server already has for every device it last held, so it can trim its outbox.
  auto lease = context_.session_readers.acquire();
  std::vector<pj::CommittedSeq> out;
  for (const auto& device : store::listDevices(lease.db())) {
    if (device["gateway_id"] == gateway_id && device["last_batch_seq"].get<int64_t>() > 0) {
      out.push_back({device["serial"].get<std::string>(), device["last_batch_seq"].get<uint64_t>()});
    }
  }
  return out;
}

Hub::Admission Hub::admit(const std::string& serial, uint64_t seq, uint64_t& committed_seq, uint64_t& epoch) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[serial];
  committed_seq = state.committed;
  epoch = state.epoch;
  if (seq <= state.committed) return Admission::already_committed;
  if (seq <= state.accepted) return Admission::in_flight;
  if (seq - state.committed > context_.config.max_seq_ahead) return Admission::too_far;
  if (seq != state.accepted + 1) return Admission::gap;
  state.accepted = seq;
  return Admission::accept;
}

void Hub::committed(const std::string& serial, uint64_t seq) {
  std::string gateway;
  uint64_t ack = 0;
  {
    std::lock_guard lock(mutex_);
    auto& state = sequences_[serial];
    // The store commits a device's batches only in seq order, one step at a time, so seq is contiguous here.
    state.committed = std::max(state.committed, seq);
    state.accepted = std::max(state.accepted, state.committed);
    ack = state.committed;
    const auto it = device_gateway_.find(serial);
    if (it != device_gateway_.end()) gateway = it->second;
  }
  if (!gateway.empty()) sendTo(gateway, pj::Ack{serial, ack});
}

void Hub::failed(const std::string& serial, uint64_t seq, uint64_t epoch, const std::string& reason) {
  std::string gateway;
  uint64_t committed = 0;
  {
    std::lock_guard lock(mutex_);
    auto& state = sequences_[serial];
    if (epoch != state.epoch) return;
    // The batches reserved after this one will reach the store after a missing seq and be refused there too.
    ++state.epoch;
    state.accepted = state.committed;
    committed = state.committed;
    const auto it = device_gateway_.find(serial);
    if (it != device_gateway_.end()) gateway = it->second;
  }
  if (gateway.empty()) return;
  pj::Error error;
  error.code = pj::ErrorCode::internal;
  error.field = "seq";
  error.message = "batch seq " + std::to_string(seq) + " of " + serial + " not stored (" + reason +
                  "); committed up to " + std::to_string(committed) + ": keep the rest and send it again";
  sendTo(gateway, error);
}

void Hub::sendTo(const std::string& gateway_id, const pj::Message& message) {
  std::shared_ptr<WebSocketPeer> peer;
  {
    std::lock_guard lock(mutex_);
    const auto it = gateways_.find(gateway_id);
    if (it != gateways_.end()) peer = it->second.lock();
  }
  if (peer) peer->send(std::make_shared<const std::string>(pj::serialize(message)), false);
}

int64_t Hub::intervalFor(double max_rate_hz) const {
  const double cap = context_.config.live_max_rate_hz;
  const double rate = max_rate_hz > 0 ? std::min(max_rate_hz, cap) : cap;
  return std::max<int64_t>(1, std::llround(1e9 / rate));
}

namespace {

// Appends the picked samples of in to out, keeping at most limit samples (the newest).
void appendBounded(pj::MeasurementColumns& out, const pj::MeasurementColumns& in, const std::vector<size_t>& picked,
                   size_t limit) {
  for (const size_t i : picked) {
    out.push(in.t_ns[i], in.angle_rad[i], in.sigma_rad[i], in.stationary[i] != 0, in.bias_radps[i], in.status[i]);
  }
  if (out.size() <= limit) return;
  const auto excess = static_cast<std::ptrdiff_t>(out.size() - limit);
  const auto trim = [excess](auto& column) { column.erase(column.begin(), column.begin() + excess); };
  trim(out.t_ns);
  trim(out.angle_rad);
  trim(out.sigma_rad);
  trim(out.stationary);
  trim(out.bias_radps);
  trim(out.status);
}

}  // namespace

void Hub::publishBatch(const pj::MeasurementBatch& batch) {
  const auto& in = batch.samples;
  if (in.size() == 0) return;
  std::lock_guard lock(mutex_);
  auto& device = liveDevice(batch.device);
  const size_t last = in.size() - 1;
  // Sample period smoothed over batches (a late, bursty batch must not look like a faster device).
  double period_ns = 0;
  if (device.last_t_ns > 0 && in.t_ns[last] > device.last_t_ns) {
    period_ns = static_cast<double>(in.t_ns[last] - device.last_t_ns) / static_cast<double>(in.size());
  } else if (in.size() >= 2 && in.t_ns[last] > in.t_ns[0]) {
    period_ns = static_cast<double>(in.t_ns[last] - in.t_ns[0]) / static_cast<double>(last);
  }
  if (period_ns > 0) {
    const double smoothed = device.source_rate_hz > 0 ? 0.9 * 1e9 / device.source_rate_hz + 0.1 * period_ns : period_ns;
    device.source_rate_hz = 1e9 / smoothed;
  }
  const double source_rate_hz = device.source_rate_hz;
  device.last_angle_rad = in.angle_rad[last];
  device.last_t_ns = in.t_ns[last];
  device.stationary = in.stationary[last] != 0;
  device.update.last_seen_ns = std::max(device.update.last_seen_ns, in.t_ns[last]);
  // The live intervals of the browsers that want this device: each is decimated once, whatever the browser count.
  std::set<int64_t> intervals;
  for (const auto& [key, browser] : browsers_) {
    if (browser.all || browser.devices.count(batch.device)) intervals.insert(browser.interval_ns);
  }
  std::vector<size_t> picked;
  for (const int64_t interval_ns : intervals) {
    // The latest sample of each interval that this batch reaches, so the browser sees the newest value at once;
    // an interval already served by an earlier batch is skipped. A clock that jumps back restarts the count.
    int64_t& sent = device.last_interval.try_emplace(interval_ns, std::numeric_limits<int64_t>::min()).first->second;
    const double out_rate = 1e9 / static_cast<double>(interval_ns);
    // A device no faster than this browser's rate gets every sample (time jitter would otherwise put two
    // samples in one interval now and then and drop one).
    const bool every_sample = source_rate_hz > 0 && source_rate_hz <= 1.25 * out_rate;
    const int64_t first_interval = in.t_ns[0] / interval_ns;
    if (sent != std::numeric_limits<int64_t>::min() && first_interval < sent - std::max<int64_t>(1, 1'000'000'000 / interval_ns)) {
      sent = std::numeric_limits<int64_t>::min();
    }
    picked.clear();
    for (size_t i = 0; i < in.size(); ++i) {
      const int64_t interval = in.t_ns[i] / interval_ns;
      if (!every_sample) {
        if (interval <= sent) continue;
        if (i + 1 < in.size() && in.t_ns[i + 1] / interval_ns == interval) continue;  // a later one is in this interval
      }
      picked.push_back(i);
      sent = interval;
    }
    if (picked.empty()) continue;
    auto& live = live_pending_[interval_ns][batch.device];
    live.device = batch.device;
    live.decimation = static_cast<uint32_t>(std::clamp(std::round(source_rate_hz / out_rate), 1.0, 1e6));
    appendBounded(live.samples, in, picked, pj::Limits{}.max_samples_per_batch);
  }
  // Forget intervals no browser uses any more (a browser may change its rate with every subscribe).
  std::erase_if(device.last_interval, [&](const auto& entry) { return intervals.count(entry.first) == 0; });
  if (!live_pending_.empty()) armLiveTick();
}

void Hub::armLiveTick() {
  if (live_tick_armed_ || closed_) return;
  live_tick_armed_ = true;
  const auto tick = std::chrono::milliseconds(context_.config.live_tick_ms);
  live_tick_.expires_at(std::max(std::chrono::steady_clock::now(), last_live_tick_ + tick));
  live_tick_.async_wait([this](const boost::system::error_code& error) {
    if (!error) sendLive();
  });
}

void Hub::sendLive() {
  // Entries per message: within the protocol's bounds (a message <= 1 MiB; one entry of 4096 samples is < 400 kB).
  const size_t max_entries = pj::Limits{}.max_live_batches;
  constexpr size_t kMaxMessageBytes = 512 * 1024;
  std::vector<std::pair<std::shared_ptr<const std::string>, std::vector<std::shared_ptr<WebSocketPeer>>>> out;
  {
    std::lock_guard lock(mutex_);
    live_tick_armed_ = false;
    last_live_tick_ = std::chrono::steady_clock::now();
    if (closed_) return;
    const auto pending = std::move(live_pending_);
    live_pending_.clear();
    // Each device's entry serialized once per live interval, shared by every browser of that interval.
    std::map<int64_t, std::vector<std::pair<const std::string*, std::string>>> entries;
    for (const auto& [interval_ns, devices] : pending) {
      auto& list = entries[interval_ns];
      for (const auto& [serial, live] : devices) {
        list.emplace_back(&serial, std::string());
        pj::serializeTo(list.back().second, live);
      }
    }
    // Browsers that want the same entries share the messages (all of them, when every page subscribes to "*").
    std::map<std::vector<const std::string*>, std::vector<std::shared_ptr<WebSocketPeer>>> audiences;
    std::vector<const std::string*> wanted;
    for (const auto& [key, browser] : browsers_) {
      const auto list = entries.find(browser.interval_ns);
      if (list == entries.end()) continue;
      wanted.clear();
      for (const auto& [serial, text] : list->second) {
        if (browser.all || browser.devices.count(*serial)) wanted.push_back(&text);
      }
      if (wanted.empty()) continue;
      if (auto peer = browser.peer.lock()) audiences[wanted].push_back(std::move(peer));
    }
    for (auto& [texts, peers] : audiences) {
      for (size_t first = 0; first < texts.size();) {
        size_t end = first, bytes = 0;
        while (end < texts.size() && end - first < max_entries && (end == first || bytes + texts[end]->size() <= kMaxMessageBytes)) {
          bytes += texts[end++]->size();
        }
        std::string message;
        message.reserve(bytes + 64);
        pj::serializeLiveTo(message, {texts.begin() + static_cast<std::ptrdiff_t>(first), texts.begin() + static_cast<std::ptrdiff_t>(end)});
        out.emplace_back(std::make_shared<const std::string>(std::move(message)), peers);
        first = end;
      }
    }
  }
  for (const auto& [text, peers] : out) {
    for (const auto& peer : peers) peer->send(text, true);
  }
}

void Hub::addBrowser(const std::shared_ptr<WebSocketPeer>& peer) {
  std::lock_guard lock(mutex_);
  auto& browser = browsers_[peer.get()];
  browser.peer = peer;
  browser.interval_ns = intervalFor(0);
}

void Hub::removeBrowser(const WebSocketPeer* peer) {
  std::lock_guard lock(mutex_);
  const auto it = browsers_.find(peer);
  if (it == browsers_.end()) return;
  subscribed_names_ -= it->second.devices.size();
  browsers_.erase(it);
}

size_t Hub::subscribedNames() {
  std::lock_guard lock(mutex_);
  return subscribed_names_;
}

std::string Hub::subscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices, double max_rate_hz) {
  std::vector<pj::DeviceUpdate> snapshot;
  std::shared_ptr<WebSocketPeer> target;
  {
    std::lock_guard lock(mutex_);
    const auto it = browsers_.find(peer);
    if (it == browsers_.end()) return "";
    // Names are counted before anything is applied, so that a refused subscribe costs no memory at all.
    std::set<std::string_view> fresh;
    for (const auto& device : devices) {
      if (device != "*" && !it->second.devices.contains(device)) fresh.insert(device);
    }
    const size_t per_socket = context_.config.max_subscriptions;
    const size_t total = context_.config.max_subscribed_names;
    if (it->second.devices.size() + fresh.size() > per_socket) {
      ++context_.metrics.subscribe_refused;
      return "subscribe refused: this connection would hold " + std::to_string(it->second.devices.size() + fresh.size()) +
             " device names, over --max-subscriptions " + std::to_string(per_socket) + " (\"*\" counts as one)";
    }
    if (subscribed_names_ + fresh.size() > total) {
      ++context_.metrics.subscribe_refused;
      return "subscribe refused: the server holds " + std::to_string(subscribed_names_) +
             " subscribed names of --max-subscribed-names " + std::to_string(total) + "; try again later";
    }
    subscribed_names_ += fresh.size();
    target = it->second.peer.lock();
    it->second.interval_ns = intervalFor(max_rate_hz);  // the latest subscribe sets the connection's rate
    for (const auto& device : devices) {
      if (device == "*") {
        it->second.all = true;
        for (const auto& [serial, live] : devices_) snapshot.push_back(live.update);
      } else {
        it->second.devices.insert(device);
        if (const auto found = devices_.find(device); found != devices_.end()) snapshot.push_back(found->second.update);
      }
    }
  }
  // The current status of every subscribed device first, so a fresh page does not wait for a change.
  if (target) {
    for (const auto& update : snapshot) target->send(std::make_shared<const std::string>(pj::serialize(update)), false);
  }
  return "";
}

void Hub::unsubscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices) {
  std::lock_guard lock(mutex_);
  const auto it = browsers_.find(peer);
  if (it == browsers_.end()) return;
  for (const auto& device : devices) {
    if (device == "*") {
      it->second.all = false;
      subscribed_names_ -= it->second.devices.size();
      it->second.devices.clear();
    } else {
      subscribed_names_ -= it->second.devices.erase(device);
    }
  }
}

void Hub::publish(const std::string& serial, const pj::Message& message, bool droppable) {
  std::vector<std::shared_ptr<WebSocketPeer>> targets;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [key, browser] : browsers_) {
      if (browser.all || browser.devices.count(serial)) {
        if (auto peer = browser.peer.lock()) targets.push_back(std::move(peer));
      }
    }
  }
  if (targets.empty()) return;
  auto text = std::make_shared<const std::string>(pj::serialize(message));
  for (const auto& peer : targets) peer->send(text, droppable);
}

void Hub::dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                   uint32_t timeout_ms, const std::string& requested_by) {
  std::shared_ptr<WebSocketPeer> gateway;
  auto timer = std::make_shared<net::steady_timer>(context_.io);
  {
    std::lock_guard lock(mutex_);
    auto& pending = commands_[id] = Pending{serial, "", kind, pj::CommandPhase::pending, requested_by, timer};
    if (const auto holder = device_gateway_.find(serial); holder != device_gateway_.end()) {
      if (const auto it = gateways_.find(holder->second); it != gateways_.end()) gateway = it->second.lock();
      if (gateway) pending.gateway_id = holder->second;
    }
  }
  setPhase(id, pj::CommandPhase::pending, "", "");
  if (!gateway) {
    setPhase(id, pj::CommandPhase::failed, "device_offline", "no connected gateway holds device " + serial);
    return;
  }
  pj::Command command;
  command.id = std::to_string(id);
  command.device = serial;
  command.kind = kind;
  command.args = args;
  command.timeout_ms = timeout_ms;
  gateway->send(std::make_shared<const std::string>(pj::serialize(command)), false);
  setPhase(id, pj::CommandPhase::sent, "", "");
  // The gateway reports timed_out itself after timeout_ms; the server's own deadline adds a grace period for the
  // round trip, so a command is never left hanging if the gateway vanishes.
  timer->expires_after(std::chrono::milliseconds(timeout_ms) + std::chrono::seconds(2));
  timer->async_wait([this, id](const boost::system::error_code& error) {
    if (error) return;
    ++context_.metrics.commands_timed_out;
    setPhase(id, pj::CommandPhase::timed_out, "no_response", "no final result from the gateway in time");
  });
}

bool Hub::commandResult(const pj::CommandResult& result, const std::string& gateway_id) {
  int64_t id = 0;
  try {
    size_t used = 0;
    id = std::stoll(result.id, &used);
    if (used != result.id.size()) return false;
  } catch (const std::exception&) {
    return false;
  }
  {
    std::lock_guard lock(mutex_);
    const auto it = commands_.find(id);
    if (it == commands_.end()) return true;  // already final: a late result, harmless
    if (it->second.gateway_id != gateway_id) return false;
  }
  pj::CommandPhase phase = pj::CommandPhase::acknowledged;
  switch (result.state) {
    case pj::CommandState::acknowledged: phase = pj::CommandPhase::acknowledged; break;
    case pj::CommandState::done: phase = pj::CommandPhase::done; break;
    case pj::CommandState::failed: phase = pj::CommandPhase::failed; break;
    case pj::CommandState::timed_out: phase = pj::CommandPhase::timed_out; break;
  }
  setPhase(id, phase, result.code, result.message);
  return true;
}

void Hub::setPhase(int64_t id, pj::CommandPhase phase, const std::string& code, const std::string& message) {
  pj::CommandUpdate update;
  {
    std::lock_guard lock(mutex_);
    const auto it = commands_.find(id);
    if (it == commands_.end()) return;  // already final (e.g. a late result after timed_out)
    it->second.phase = phase;
    update.id = std::to_string(id);
    update.device = it->second.serial;
    update.kind = it->second.kind;
    update.phase = phase;
    update.code = code;
    update.message = message;
    update.t_ns = nowNs();
    const bool final = phase == pj::CommandPhase::done || phase == pj::CommandPhase::failed ||
                       phase == pj::CommandPhase::timed_out;
    if (final) {
      it->second.timer->cancel();
      commands_.erase(it);
    }
  }
  const std::string state = pj::name(phase);
  const int64_t t = update.t_ns;
  context_.writer.push({[id, state, code, message, t](Database& db) { store::updateCommand(db, id, state, code, message, t); },
                        nullptr},
                       std::chrono::seconds(5));
  log(LogLevel::info, "command_state", {{"id", id}, {"device", update.device}, {"state", state}, {"code", code}});
  publish(update.device, update, false);
}

void Hub::closeAll() {
  std::vector<std::shared_ptr<WebSocketPeer>> peers;
  {
    std::lock_guard lock(mutex_);
    for (auto& [id, gateway] : gateways_) {
      if (auto peer = gateway.lock()) peers.push_back(peer);
    }
    for (auto& [key, browser] : browsers_) {
      if (auto peer = browser.peer.lock()) peers.push_back(peer);
    }
    for (auto& [id, command] : commands_) command.timer->cancel();
    closed_ = true;
    live_tick_.cancel();
    live_pending_.clear();
  }
  for (const auto& peer : peers) peer->closeGoingAway();
}

}  // namespace rams::server
