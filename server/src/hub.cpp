#include "hub.hpp"

#include "cluster_link.hpp"

#include "rams/proto/json/codec.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server {

Hub::Hub(Context& context)
    : live(context.io, context.config, context.metrics),
      devices(live),
      ledger(context.config.max_seq_ahead),
      commands(context, devices, live),
      context_(context) {
  auto lease = context.readers.acquire();
  for (const auto& device : lease.db().listDevices()) {
    devices.seed(device.serial, device.gateway_id, device.name, device.firmware, device.last_seen_ns, device.axis);
  }
}

std::string Hub::subscribe(const WebSocketPeer* peer, const std::vector<std::string>& names, double max_rate_hz) {
  const auto subscribed = live.subscribe(peer, names, max_rate_hz);
  if (!subscribed.refused.empty() || !subscribed.peer) return subscribed.refused;
  for (const auto& update : devices.snapshot(names)) {
    subscribed.peer->send(std::make_shared<const std::string>(pj::serialize(update)), false);
  }
  return "";
}

void Hub::batchAccepted(const pj::MeasurementBatch& batch) {
  showBatch(batch);
  if (context_.cluster) context_.cluster->batchCommitted(batch);
}

void Hub::showBatch(const pj::MeasurementBatch& batch) {
  const auto& in = batch.samples;
  if (in.size() == 0) return;
  const size_t last = in.size() - 1;
  devices.sampleSeen(batch.device, in.t_ns[last], in.angle_rad[last], in.stationary[last] != 0);
  live.publishBatch(batch);
}

bool Hub::showSummary(const std::string& serial, const pj::BatchSummary& summary, bool whole_follows) {
  if (!live.publishSummary(serial, summary, whole_follows)) return false;
  devices.sampleSeen(serial, summary.last_t_ns, summary.last_angle_rad, summary.last_stationary);
  return true;
}

void Hub::closeAll() {
  commands.closeAll();
  live.closeAll();
  for (const auto& peer : devices.gateways()) peer->closeGoingAway();
}

}  // namespace rams::server
