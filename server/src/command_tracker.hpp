// The life of a command after REST stored it: sent to the gateway holding the device, then followed through
// pending -> sent -> acknowledged -> done | failed | timed_out. Each phase is stored (commands table), logged and
// pushed to the device's browsers as a command_update; only the gateway the command was sent to may report on it.
// Instances sharing one database (cluster_link.hpp): a command posted here for a device another instance's gateway
// holds is relayed to that instance, which dispatches it and stores and announces the phases it sets; this one
// shows them to its browsers, and times the command out itself should the holder go silent.
#pragma once
#include <boost/asio.hpp>

#include <functional>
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
  // A command on its way to the instance whose gateway holds its device.
  struct Relayed {
    pj::Command command;      // as that instance sends it to its gateway
    std::string requested_by;
    std::string holder;       // the instance that is to dispatch it
    int64_t created_ns = 0;   // when this instance relayed it (UTC)
  };
  // How commands travel between instances. Set once, before any command, by the cluster link, and only when the
  // instances share one database (their command ids are then one sequence).
  struct Relay {
    std::function<bool(const Relayed&)> forward;             // false: it could not be handed over
    std::function<void(const pj::CommandUpdate&)> announce;  // every phase this instance sets
    std::chrono::milliseconds window = kRelayWindow;          // see kRelayWindow (shorter in tests)
  };

  CommandTracker(Context& context, DeviceRegistry& devices, LiveFanout& live)
      : context_(context), devices_(devices), live_(live) {}

  void setRelay(Relay relay) { relay_ = std::move(relay); }

  // Sends a stored (pending) command to the gateway holding the device and tracks it to a final state: failed at
  // once when no connected gateway holds the device, timed_out when no final result came within timeout_ms plus a
  // grace period for the round trip. A device another instance holds: relayed there (with a relay), or failed
  // held_elsewhere (without); timed_out after timeout_ms plus twice the grace when the holder reports no end.
  void dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                uint32_t timeout_ms, const std::string& requested_by);
  // Only from the gateway the command was sent to; false (nothing changes) from any other, or for an id that is
  // not a command's. A result for a command already final changes nothing and is accepted (true).
  bool result(const pj::CommandResult& result, const std::string& gateway_id);
  // Another instance relayed a command to this one, its holder: dispatched as a local one (its requester
  // announced pending). One that arrives later than kRelayWindow after it was relayed fails relay_expired
  // instead, since its requester times it out before this instance would. Returns why it was refused, or "".
  std::string relayed(const Relayed& relayed);
  // A phase another instance set: shown to this instance's browsers, and the end of this instance's wait for a
  // command it relayed.
  void remotePhase(const pj::CommandUpdate& update);
  // Commands not final yet.
  size_t open();
  // Cancels every deadline (the server stops).
  void closeAll();

  // The grace period the server waits past a command's timeout_ms for the gateway's own timed_out.
  static constexpr auto kGrace = std::chrono::seconds(2);
  // A relayed command reaches its holder within this or not at all: its requester's deadline is the holder's
  // (timeout_ms + kGrace from dispatch) plus this. Long enough for JetStream to get over the loss of the
  // stream's leader (an election: 4-9 s in nats-server; up to 7.6 s measured here on a loaded machine;
  // NatsBus::kDurableAttempts resends for as long).
  static constexpr auto kRelayWindow = std::chrono::seconds(15);

 private:
  struct Pending {
    std::string serial;
    std::string gateway_id;  // the gateway it was sent to: the only one whose command_result counts
    pj::CommandKind kind;
    pj::CommandPhase phase;
    std::string requested_by;
    std::shared_ptr<net::steady_timer> timer;
    std::string holder;  // set when relayed to that instance: it reports the phases, this one only waits
  };

  // Tracks the command as sent to the gateway (none: fails device_offline); announce_pending: its pending is news.
  void dispatchHere(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                    uint32_t timeout_ms, const std::string& requested_by, bool announce_pending);
  void relayTo(const std::string& holder, int64_t id, const std::string& serial, pj::CommandKind kind,
               const nlohmann::json& args, uint32_t timeout_ms, const std::string& requested_by);
  std::shared_ptr<net::steady_timer> track(int64_t id, Pending pending);
  // Its deadline: timed_out no_response with this message unless final before.
  void expireAfter(int64_t id, const std::shared_ptr<net::steady_timer>& timer, std::chrono::milliseconds after,
                   std::string message);
  void setPhase(int64_t id, pj::CommandPhase phase, const std::string& code, const std::string& message);

  Context& context_;
  DeviceRegistry& devices_;
  LiveFanout& live_;
  Relay relay_;
  std::mutex mutex_;
  std::map<int64_t, Pending> commands_;
};

}  // namespace rams::server
