// The server's live state, composed of four parts with one job each:
//   LiveFanout (live_fanout.hpp)         browsers, their subscriptions, decimation and packing for /ws/live;
//   DeviceRegistry (device_registry.hpp) gateways, which holds and which owns each device, its live status;
//   IngestLedger (ingest_ledger.hpp)     exactly-once bookkeeping per (device, seq), cumulative acks;
//   CommandTracker (command_tracker.hpp) the life cycle of commands.
// The hub seeds them from the store at start and does what needs two of them at once.
#pragma once
#include <string>
#include <vector>

#include "command_tracker.hpp"
#include "context.hpp"
#include "device_registry.hpp"
#include "ingest_ledger.hpp"
#include "live_fanout.hpp"

namespace rams::server {

class Hub {
 public:
  explicit Hub(Context& context);

  LiveFanout live;
  DeviceRegistry devices;
  IngestLedger ledger;
  CommandTracker commands;

  // A browser subscribes (LiveFanout::subscribe); once applied, it gets the current status of every device it
  // named first, so a fresh page does not wait for a change. Returns why it was refused, or "".
  std::string subscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices, double max_rate_hz = 0);
  // A batch the ledger accepted: shown (showBatch) and, with --nats, published to the other instances.
  void batchAccepted(const pj::MeasurementBatch& batch);
  // Its newest sample becomes the device's live status, its decimated samples go to the browsers at the next live
  // tick. Also for a batch another instance committed (cluster_link.hpp).
  void showBatch(const pj::MeasurementBatch& batch);
  // Another instance's batch known by its summary: when no browser wants the device, the summary does what
  // showBatch would (live status, live rate) and this returns true; else false, and the caller shows the batch.
  // whole_follows false (the batch was published as its summary alone): the summary does that in any case, the
  // browsers get no samples of it, and this returns true.
  bool showSummary(const std::string& serial, const pj::BatchSummary& summary, bool whole_follows = true);
  // Closes every gateway and browser connection and stops the timers.
  void closeAll();

 private:
  Context& context_;
};

}  // namespace rams::server
