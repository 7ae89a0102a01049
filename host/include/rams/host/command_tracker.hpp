#pragma once
// The commands the gateway sent to its devices and not yet answered. Each waits for the device's ack or nack
// until its deadline; a calibrate, once acknowledged, then waits for its calibration result
// (kCalibrationResultTimeout). What becomes of a command is a CommandOutcome, which the gateway reports as
// command_result. Single-threaded, on the gateway's io_context.
#include <chrono>
#include <cstdint>
#include <list>
#include <optional>
#include <string>
#include <vector>

#include "rams/proto/json/messages.hpp"

namespace rams::host {

class DeviceLink;

/// Longest wait for a calibration result after the device acknowledged start_calibration (an operator moves
/// the surface through three positions meanwhile).
inline constexpr std::chrono::minutes kCalibrationResultTimeout{15};

struct PendingCommand {
  std::string id;
  const DeviceLink* link;  ///< the device's link: the device the command went to
  std::string device;      ///< its serial
  proto::json::CommandKind kind;
  std::uint16_t sequence;  ///< of the command frame, which the device's ack/nack names
  bool acknowledged = false;
  std::chrono::steady_clock::time_point deadline;
};

struct CommandOutcome {
  std::string id;
  std::string device;
  proto::json::CommandState state;
  std::string code;
  std::string message;
};

class CommandTracker {
 public:
  void add(PendingCommand command) { commands_.push_back(std::move(command)); }

  /// The calibrate command running on this device, if any.
  const PendingCommand* activeCalibration(const DeviceLink* link) const;

  struct Answered {
    CommandOutcome outcome;
    bool refresh_hello = false;  ///< the command changed what the hello says: ask the device for a fresh one
  };
  /// The device's ack (ok) or nack with `result` for command frame `sequence`; nullopt when no command waits
  /// for it. A nack fails the command, an ack finishes it, except a calibrate, which then waits for its result.
  std::optional<Answered> answer(const DeviceLink* link, std::uint16_t sequence, bool ok, std::uint8_t result,
                                 std::chrono::steady_clock::time_point now);
  /// The calibrate command's result arrived: it ends (done) with this code and message.
  CommandOutcome finishCalibration(const PendingCommand& calibration, std::string code, std::string message);

  /// Every command still waiting on this device fails with code and message (the link went down).
  std::vector<CommandOutcome> failDevice(const DeviceLink* link, const std::string& code, const std::string& message);
  /// Every command still waiting fails (the gateway stops).
  std::vector<CommandOutcome> failAll(const std::string& code, const std::string& message);
  /// The commands whose deadline passed, timed out.
  std::vector<CommandOutcome> expire(std::chrono::steady_clock::time_point now);

  std::size_t pending() const { return commands_.size(); }
  std::uint64_t timedOut() const { return timed_out_; }

 private:
  std::list<PendingCommand> commands_;
  std::uint64_t timed_out_ = 0;
};

}  // namespace rams::host
