// Live data, device presence and commands between rams-server instances on one NATS cluster (--nats;
// nats_bus.hpp). Live data and presence on core NATS: live data is stored by the instance that committed it, and
// presence is refreshed anyway. Commands on JetStream (stream RAMS_COMMANDS, subjects rams.commands.>), only when
// the instances share one PostgreSQL database, so that one command id means one command everywhere.
// One device per subject; each payload is the proto/json message the browsers or the gateways already get:
//   rams.live.<serial>      measurement_batch  every batch this instance committed, as its own browsers get it;
//                                              another instance shows it to its browsers (Hub::showBatch); header
//                                              Rams-Batch-Summary (batch_summary.hpp): what that instance needs
//                                              of it while none of its browsers watches the device (Hub::showSummary),
//                                              so that it parses the batch only when one does
//   rams.presence.<serial>  device_update      a device this instance's gateways hold, on every change and every
//                                              kPresencePeriod; another instance shows it held while refreshed,
//                                              down kPresenceExpiry after the last refresh or at once on link down
//   rams.commands.request.<serial>  command  a command posted to this instance for a device another instance's
//                                          gateway holds (CommandTracker::relayTo); headers Rams-Holder (that
//                                          instance: the only one to act on it), Rams-Requested-By, Rams-Relayed-Ns
//   rams.commands.update.<serial>   command_update  every phase this instance sets of any command; another
//                                          instance shows it to its browsers and ends its wait for one it relayed
// An instance ignores its own messages (the bus drops them by instance id). Without --nats there is no link.
#pragma once
#include <boost/asio.hpp>

#include <chrono>
#include <string>

#include "nats_bus.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::server {

struct Context;
class Hub;

namespace pj = rams::proto::json;

class ClusterLink {
 public:
  static constexpr std::chrono::milliseconds kPresencePeriod{1000};
  static constexpr std::chrono::milliseconds kPresenceExpiry = 3 * kPresencePeriod;
  static constexpr std::chrono::milliseconds kCloseTimeout{2000};
  static constexpr const char* kLivePrefix = "rams.live.";
  static constexpr const char* kPresencePrefix = "rams.presence.";
  static constexpr const char* kCommandStream = "RAMS_COMMANDS";
  static constexpr const char* kCommandSubjects = "rams.commands.>";
  static constexpr const char* kCommandRequestPrefix = "rams.commands.request.";
  static constexpr const char* kCommandUpdatePrefix = "rams.commands.update.";
  static constexpr const char* kHolderHeader = "Rams-Holder";
  static constexpr const char* kRequestedByHeader = "Rams-Requested-By";
  static constexpr const char* kRelayedNsHeader = "Rams-Relayed-Ns";
  static constexpr const char* kBatchSummaryHeader = "Rams-Batch-Summary";

  // Subscribes on the bus and registers with the hub's device registry (and, on a shared database, its command
  // tracker); connects at start().
  ClusterLink(Context& context, Hub& hub);

  void start();
  // Before the hub closes its connections: stops the presence timer and closes the bus (bounded wait).
  void stop();

  // A batch this instance committed (Hub::batchAccepted).
  void batchCommitted(const pj::MeasurementBatch& batch);

  const NatsBus& bus() const { return bus_; }

 private:
  void heldChanged(const pj::DeviceUpdate& update);  // DeviceRegistry::onHeldChange
  // "" when shown, else why the message was refused (NatsBus::Handler).
  std::string receivedLive(const NatsBus::Message& message);
  std::string receivedPresence(const NatsBus::Message& message);
  std::string receivedCommand(const NatsBus::Message& message);
  std::string receivedCommandUpdate(const NatsBus::Message& message);
  void armPresence();  // the periodic refresh and expiry

  Context& context_;
  Hub& hub_;
  NatsBus bus_;
  boost::asio::steady_timer presence_timer_;  // on a strand of its own: stop() cancels it there
};

// This instance's id in its messages: host name, process id and a random part (two processes never share one).
std::string newInstanceId();

}  // namespace rams::server
