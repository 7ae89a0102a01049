// Live data, device presence and commands between rams-server instances on one NATS cluster (--nats;
// nats_bus.hpp). Live data and presence on core NATS: live data is stored by the instance that committed it, and
// presence is refreshed anyway. Commands on JetStream (stream RAMS_COMMANDS, subjects rams.commands.>), only when
// the instances share one PostgreSQL database, so that one command id means one command everywhere.
// One device per subject; each payload is the proto/json message the browsers or the gateways already get:
//   rams.live.<serial>      measurement_batch  every batch this instance committed, with header Rams-Batch-Summary
//                                              (batch_summary.hpp): what another instance needs of it while none
//                                              of its browsers watches the device (Hub::showSummary: the REST live
//                                              field, the live rate). Whole, as this instance's own browsers get
//                                              it, only while another instance announces it watches the device
//                                              (rams.interest); else the header alone with an empty payload. A
//                                              receiver shows a whole batch to its browsers (Hub::showBatch) and
//                                              parses it only when one of them wants the device
//   rams.presence.<serial>  device_update      a device this instance's gateways hold, on every change and every
//                                              kPresencePeriod; another instance shows it held while refreshed,
//                                              down kPresenceExpiry after the last refresh or at once on link down
//   rams.commands.request.<serial>  command  a command posted to this instance for a device another instance's
//                                          gateway holds (CommandTracker::relayTo); headers Rams-Holder (that
//                                          instance: the only one to act on it), Rams-Requested-By, Rams-Relayed-Ns
//   rams.commands.update.<serial>   command_update  every phase this instance sets of any command; another
//                                          instance shows it to its browsers and ends its wait for one it relayed
// and one subject for all devices:
//   rams.interest           interest.hpp text  the devices this instance's browsers watch ("*", serials, or ""),
//                                              on every change and every kPresencePeriod while not ""; another
//                                              instance publishes those devices' batches whole until
//                                              kInterestExpiry after the last refresh (PeerInterest), or until ""
//                                              (sent at stop). A browser here that starts watching a device gets
//                                              its samples from the next batch its holder commits after the
//                                              announcement (at most kPresencePeriod later if that one was lost)
// An instance ignores its own messages (the bus drops them by instance id). Without --nats there is no link.
#pragma once
#include <boost/asio.hpp>

#include <atomic>
#include <chrono>
#include <mutex>
#include <string>

#include "nats_bus.hpp"
#include "peer_interest.hpp"
#include "rams/proto/json/interest.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::server {

struct Context;
class Hub;

namespace pj = rams::proto::json;

class ClusterLink {
 public:
  static constexpr std::chrono::milliseconds kPresencePeriod{1000};
  static constexpr std::chrono::milliseconds kPresenceExpiry = 3 * kPresencePeriod;
  static constexpr std::chrono::milliseconds kInterestExpiry = kPresenceExpiry;
  static constexpr std::chrono::milliseconds kCloseTimeout{2000};
  static constexpr const char* kLivePrefix = "rams.live.";
  static constexpr const char* kInterestSubject = "rams.interest";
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

  struct Stats {
    std::atomic<uint64_t> live_whole{0};    // committed batches published whole (another instance watches)
    std::atomic<uint64_t> live_summary{0};  // committed batches published as their summary header alone
  };
  const NatsBus& bus() const { return bus_; }
  const Stats& stats() const { return stats_; }
  size_t interestedInstances() const { return peer_interest_.instances(); }

 private:
  void heldChanged(const pj::DeviceUpdate& update);  // DeviceRegistry::onHeldChange
  // "" when shown, else why the message was refused (NatsBus::Handler).
  std::string receivedLive(const NatsBus::Message& message);
  std::string receivedPresence(const NatsBus::Message& message);
  std::string receivedCommand(const NatsBus::Message& message);
  std::string receivedCommandUpdate(const NatsBus::Message& message);
  std::string receivedInterest(const NatsBus::Message& message);
  // Publishes what this instance's browsers watch: when it changed since the last announcement, and with
  // refresh also when it did not (unless nothing is watched).
  void announceInterest(bool refresh);
  void armPresence();  // the periodic refresh and expiry

  Context& context_;
  Hub& hub_;
  NatsBus bus_;
  boost::asio::steady_timer presence_timer_;  // on a strand of its own: stop() cancels it there
  PeerInterest peer_interest_{kInterestExpiry};
  std::mutex announce_mutex_;    // one announcement at a time, so that the last one sent is the latest
  pj::Interest announced_;       // under announce_mutex_
  bool stopped_ = false;         // under announce_mutex_: stop() announced "" and nothing follows it
  Stats stats_;
};

// This instance's id in its messages: host name, process id and a random part (two processes never share one).
std::string newInstanceId();

}  // namespace rams::server
