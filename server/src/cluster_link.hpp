// Live data and device presence between rams-server instances on one NATS cluster (--nats; nats_bus.hpp). Core
// NATS, no JetStream: live data is stored by the instance that committed it, and presence is refreshed anyway.
// One device per subject; each payload is the proto/json message the browsers already get:
//   rams.live.<serial>      measurement_batch  every batch this instance committed, as its own browsers get it;
//                                              another instance shows it to its browsers (Hub::showBatch)
//   rams.presence.<serial>  device_update      a device this instance's gateways hold, on every change and every
//                                              kPresencePeriod; another instance shows it held while refreshed,
//                                              down kPresenceExpiry after the last refresh or at once on link down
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

  // Subscribes on the bus and registers with the hub's device registry; connects at start().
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
  void armPresence();  // the periodic refresh and expiry

  Context& context_;
  Hub& hub_;
  NatsBus bus_;
  boost::asio::steady_timer presence_timer_;  // on a strand of its own: stop() cancels it there
};

// This instance's id in its messages: host name, process id and a random part (two processes never share one).
std::string newInstanceId();

}  // namespace rams::server
