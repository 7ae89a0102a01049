// The life of a command after REST stored it: sent to the gateway holding the device, then followed through
// pending -> sent -> acknowledged -> done | failed | timed_out. Each phase is stored (commands table), logged and
// pushed to the device's browsers as a command_update; only the gateway the command was sent to may report on it.
#pragma once
#include <boost/asio.hpp>

#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>

#include "context.hpp"
#include "device_registry.hpp"
#include "live_fanout.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::server {

class CommandTracker {
 public:
  CommandTracker(Context& context, DeviceRegistry& devices, LiveFanout& live)
      : context_(context), devices_(devices), live_(live) {}

  // Sends a stored (pending) command to the gateway holding the device and tracks it to a final state: failed at
  // once when no connected gateway holds the device, timed_out when no final result came within timeout_ms plus a
  // grace period for the round trip.
  void dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                uint32_t timeout_ms, const std::string& requested_by);
  // Only from the gateway the command was sent to; false (nothing changes) from any other, or for an id that is
  // not a command's. A result for a command already final changes nothing and is accepted (true).
  bool result(const pj::CommandResult& result, const std::string& gateway_id);
  // Commands not final yet.
  size_t open();
  // Cancels every deadline (the server stops).
  void closeAll();

  // The grace period the server waits past a command's timeout_ms for the gateway's own timed_out.
  static constexpr auto kGrace = std::chrono::seconds(2);

 private:
  struct Pending {
    std::string serial;
    std::string gateway_id;  // the gateway it was sent to: the only one whose command_result counts
    pj::CommandKind kind;
    pj::CommandPhase phase;
    std::string requested_by;
    std::shared_ptr<net::steady_timer> timer;
  };

  void setPhase(int64_t id, pj::CommandPhase phase, const std::string& code, const std::string& message);

  Context& context_;
  DeviceRegistry& devices_;
  LiveFanout& live_;
  std::mutex mutex_;
  std::map<int64_t, Pending> commands_;
};

}  // namespace rams::server
