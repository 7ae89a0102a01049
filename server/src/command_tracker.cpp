#include "command_tracker.hpp"

#include "rams/proto/json/codec.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server {

void CommandTracker::dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                               uint32_t timeout_ms, const std::string& requested_by) {
  auto timer = std::make_shared<net::steady_timer>(context_.io);
  auto [gateway_id, gateway] = devices_.holder(serial);
  {
    std::lock_guard lock(mutex_);
    commands_[id] = Pending{serial, gateway_id, kind, pj::CommandPhase::pending, requested_by, timer};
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
  timer->expires_after(std::chrono::milliseconds(timeout_ms) + kGrace);
  timer->async_wait([this, id](const boost::system::error_code& error) {
    if (error) return;
    ++context_.metrics.commands_timed_out;
    setPhase(id, pj::CommandPhase::timed_out, "no_response", "no final result from the gateway in time");
  });
}

bool CommandTracker::result(const pj::CommandResult& result, const std::string& gateway_id) {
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
    const bool final = phase == pj::CommandPhase::done || phase == pj::CommandPhase::failed ||
                       phase == pj::CommandPhase::timed_out;
    if (final) {
      it->second.timer->cancel();
      commands_.erase(it);
    }
  }
  const std::string state = pj::name(phase);
  const int64_t t = update.t_ns;
  context_.writer.push({[id, state, code, message, t](Store& db) { db.updateCommand(id, state, code, message, t); },
                        nullptr},
                       std::chrono::seconds(5));
  log(LogLevel::info, "command_state", {{"id", id}, {"device", update.device}, {"state", state}, {"code", code}});
  live_.publish(update.device, update, false);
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
