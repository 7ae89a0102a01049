#include "rams/host/command_tracker.hpp"

#include "rams/proto/code_names.hpp"
#include "rams/proto/device_messages.hpp"

namespace rams::host {

namespace json = proto::json;

namespace {
// Axis, zero and configuration live in the hello: after these the server's view needs a fresh one.
bool changesHello(json::CommandKind kind) {
  return kind == json::CommandKind::set_axis || kind == json::CommandKind::zero ||
         kind == json::CommandKind::set_config || kind == json::CommandKind::accept_calibration ||
         kind == json::CommandKind::discard_calibration;
}

CommandOutcome outcomeOf(const PendingCommand& command, json::CommandState state, std::string code,
                         std::string message) {
  return {command.id, command.device, state, std::move(code), std::move(message)};
}
}  // namespace

const PendingCommand* CommandTracker::activeCalibration(const DeviceLink* link) const {
  for (const auto& command : commands_)
    if (command.link == link && command.kind == json::CommandKind::calibrate) return &command;
  return nullptr;
}

std::optional<CommandTracker::Answered> CommandTracker::answer(const DeviceLink* link, std::uint16_t sequence,
                                                               bool ok, std::uint8_t result,
                                                               std::chrono::steady_clock::time_point now) {
  for (auto it = commands_.begin(); it != commands_.end(); ++it) {
    if (it->link != link || it->sequence != sequence || it->acknowledged) continue;
    if (!ok) {
      Answered answered{outcomeOf(*it, json::CommandState::failed, proto::resultName(result),
                                  proto::describe(static_cast<proto::ResultCode>(result)))};
      commands_.erase(it);
      return answered;
    }
    if (it->kind == json::CommandKind::calibrate) {
      it->acknowledged = true;
      it->deadline = now + kCalibrationResultTimeout;
      return Answered{outcomeOf(*it, json::CommandState::acknowledged, "ok", "calibration started")};
    }
    Answered answered{outcomeOf(*it, json::CommandState::done, "ok", ""), changesHello(it->kind)};
    commands_.erase(it);
    return answered;
  }
  return std::nullopt;
}

CommandOutcome CommandTracker::finishCalibration(const PendingCommand& calibration, std::string code,
                                                 std::string message) {
  CommandOutcome outcome = outcomeOf(calibration, json::CommandState::done, std::move(code), std::move(message));
  commands_.remove_if([&](const PendingCommand& command) { return &command == &calibration; });
  return outcome;
}

std::vector<CommandOutcome> CommandTracker::failDevice(const DeviceLink* link, const std::string& code,
                                                       const std::string& message) {
  std::vector<CommandOutcome> failed;
  for (auto it = commands_.begin(); it != commands_.end();) {
    if (it->link != link) {
      ++it;
      continue;
    }
    failed.push_back(outcomeOf(*it, json::CommandState::failed, code, message));
    it = commands_.erase(it);
  }
  return failed;
}

std::vector<CommandOutcome> CommandTracker::failAll(const std::string& code, const std::string& message) {
  std::vector<CommandOutcome> failed;
  for (const auto& command : commands_) failed.push_back(outcomeOf(command, json::CommandState::failed, code, message));
  commands_.clear();
  return failed;
}

std::vector<CommandOutcome> CommandTracker::expire(std::chrono::steady_clock::time_point now) {
  std::vector<CommandOutcome> expired;
  for (auto it = commands_.begin(); it != commands_.end();) {
    if (now < it->deadline) {
      ++it;
      continue;
    }
    ++timed_out_;
    expired.push_back(outcomeOf(*it, json::CommandState::timed_out, "no_response",
                                it->acknowledged ? "no calibration result in time" : "the device did not answer in time"));
    it = commands_.erase(it);
  }
  return expired;
}

}  // namespace rams::host
