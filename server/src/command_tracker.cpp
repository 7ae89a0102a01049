#include "command_tracker.hpp"

#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server {

namespace {

// The command id of a message, or 0 when it names none.
int64_t commandId(const std::string& text) {
  try {
    size_t used = 0;
    const int64_t id = std::stoll(text, &used);
    return used == text.size() && id > 0 ? id : 0;
  } catch (const std::exception&) {
    return 0;
  }
}

}  // namespace

void CommandTracker::dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                               uint32_t timeout_ms, const std::string& requested_by) {
  // "" also when one of our gateways holds it: dispatchHere looks that gateway up.
  if (const std::string holder = devices_.remoteHolder(serial); !holder.empty()) {
    relayTo(holder, id, serial, kind, args, timeout_ms, requested_by);
    return;
  }
  dispatchHere(id, serial, kind, args, timeout_ms, requested_by, true);
}

std::shared_ptr<net::steady_timer> CommandTracker::track(int64_t id, Pending pending) {
  pending.timer = std::make_shared<net::steady_timer>(context_.io);
  std::lock_guard lock(mutex_);
  return commands_.insert_or_assign(id, std::move(pending)).first->second.timer;
}

void CommandTracker::expireAfter(int64_t id, const std::shared_ptr<net::steady_timer>& timer,
                                 std::chrono::milliseconds after, std::string message) {
  timer->expires_after(after);
  timer->async_wait([this, id, message = std::move(message)](const boost::system::error_code& error) {
    if (error) return;
    ++context_.metrics.commands_timed_out;
    setPhase(id, pj::CommandPhase::timed_out, "no_response", message);
  });
}

void CommandTracker::dispatchHere(int64_t id, const std::string& serial, pj::CommandKind kind,
                                  const nlohmann::json& args, uint32_t timeout_ms, const std::string& requested_by,
                                  bool announce_pending) {
  auto [gateway_id, gateway] = devices_.holder(serial);
  const auto timer = track(id, Pending{serial, gateway_id, kind, pj::CommandPhase::pending, requested_by, nullptr, ""});
  if (announce_pending) setPhase(id, pj::CommandPhase::pending, "", "");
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
  expireAfter(id, timer, std::chrono::milliseconds(timeout_ms) + kGrace, "no final result from the gateway in time");
}

void CommandTracker::relayTo(const std::string& holder, int64_t id, const std::string& serial, pj::CommandKind kind,
                             const nlohmann::json& args, uint32_t timeout_ms, const std::string& requested_by) {
  const auto timer = track(id, Pending{serial, "", kind, pj::CommandPhase::pending, requested_by, nullptr, holder});
  setPhase(id, pj::CommandPhase::pending, "", "");
  if (!relay_.forward) {
    setPhase(id, pj::CommandPhase::failed, "held_elsewhere",
             "device " + serial + " is held by the gateway of another rams-server instance (" + holder +
                 "), and instances with a database each cannot relay commands: send it to that instance");
    return;
  }
  Relayed relayed;
  relayed.command.id = std::to_string(id);
  relayed.command.device = serial;
  relayed.command.kind = kind;
  relayed.command.args = args;
  relayed.command.timeout_ms = timeout_ms;
  relayed.requested_by = requested_by;
  relayed.holder = holder;
  relayed.created_ns = nowNs();
  if (!relay_.forward(relayed)) {
    setPhase(id, pj::CommandPhase::failed, "relay_failed",
             "device " + serial + " is held by instance " + holder +
                 ", and the command could not be handed to it: the NATS JetStream stream of commands is not available");
    return;
  }
  ++context_.metrics.commands_relayed;
  log(LogLevel::info, "command_relayed", {{"id", id}, {"device", serial}, {"holder", holder}});
  expireAfter(id, timer, std::chrono::milliseconds(timeout_ms) + kGrace + relay_.window,
              "instance " + holder + ", which holds the device, reported no final result in time");
}

std::string CommandTracker::relayed(const Relayed& relayed) {
  const int64_t id = commandId(relayed.command.id);
  if (id == 0) return "the command id '" + relayed.command.id + "' is not a command's";
  {
    std::lock_guard lock(mutex_);
    if (commands_.contains(id)) return "";  // delivered twice: dispatched once
  }
  const pj::Command& command = relayed.command;
  const int64_t late_ms = (nowNs() - relayed.created_ns) / 1'000'000;
  if (late_ms > relay_.window.count()) {
    track(id, Pending{command.device, "", command.kind, pj::CommandPhase::pending, relayed.requested_by, nullptr, ""});
    setPhase(id, pj::CommandPhase::failed, "relay_expired",
             "the command reached the instance holding device " + command.device + " " + std::to_string(late_ms) +
                 " ms after it was relayed (at most " + std::to_string(relay_.window.count()) + " ms): not sent");
    return "";
  }
  dispatchHere(id, command.device, command.kind, command.args, command.timeout_ms, relayed.requested_by, false);
  return "";
}

void CommandTracker::remotePhase(const pj::CommandUpdate& update) {
  live_.publish(update.device, update, false);
  const int64_t id = commandId(update.id);
  std::lock_guard lock(mutex_);
  const auto it = commands_.find(id);
  if (it == commands_.end() || it->second.holder.empty()) return;  // not one this instance waits for
  it->second.phase = update.phase;
  if (pj::isFinal(update.phase)) {
    it->second.timer->cancel();
    commands_.erase(it);
  }
}

bool CommandTracker::result(const pj::CommandResult& result, const std::string& gateway_id) {
  const int64_t id = commandId(result.id);
  if (id == 0) return false;
  {
    std::lock_guard lock(mutex_);
    const auto it = commands_.find(id);
    if (it == commands_.end()) return true;  // already final: a late result, harmless
    if (it->second.gateway_id != gateway_id || !it->second.holder.empty()) return false;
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

void CommandTracker::setPhase(int64_t id, pj::CommandPhase phase, const std::string& code, const std::string& message) {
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
    if (pj::isFinal(phase)) {
      it->second.timer->cancel();
      commands_.erase(it);
    }
  }
  const std::string state = pj::name(phase);
  const int64_t t = update.t_ns;
  if (phase != pj::CommandPhase::pending) {  // stored pending by REST already
    context_.writer.push({[id, state, code, message, t](Store& db) { db.updateCommand(id, state, code, message, t); },
                          nullptr},
                         std::chrono::seconds(5));
  }
  log(LogLevel::info, "command_state", {{"id", id}, {"device", update.device}, {"state", state}, {"code", code}});
  live_.publish(update.device, update, false);
  if (relay_.announce) relay_.announce(update);
}

size_t CommandTracker::open() {
  std::lock_guard lock(mutex_);
  return commands_.size();
}

void CommandTracker::closeAll() {
  std::lock_guard lock(mutex_);
  for (auto& [id, command] : commands_) command.timer->cancel();
}

}  // namespace rams::server
