#include "ingest.hpp"

#include <memory>

#include "hub.hpp"
#include "rams/server/log.hpp"
#include "rams/server/store.hpp"
#include "storage.hpp"

namespace rams::server::ingest {

namespace {

// The ledger releases every reservation after the committed seq, and the gateway holding the device is asked to
// send the rest again; a failure from an older epoch (a batch behind one that failed) changes nothing.
void release(Context& context, const pj::MeasurementBatch& batch, const std::string& gateway_id, uint64_t epoch,
             const std::string& reason) {
  const auto committed = context.hub->ledger.failed({batch.device, gateway_id}, epoch);
  if (!committed) return;
  pj::Error error;
  error.code = pj::ErrorCode::internal;
  error.field = "seq";
  error.message = "batch seq " + std::to_string(batch.seq) + " of " + batch.device + " not stored (" + reason +
                  "); committed up to " + std::to_string(*committed) + ": keep the rest and send it again";
  context.hub->devices.sendToHolder(batch.device, error);
}

void storageFailed(Context& context, const pj::MeasurementBatch& batch, const std::string& gateway_id, uint64_t epoch,
                   const std::string& error) {
  if (context.storage.failed(error, nowNs())) {
    log(LogLevel::error, "storage_failing",
        {{"device", batch.device}, {"seq", batch.seq}, {"reason", error},
         {"detail", "batches are not stored and not acknowledged; gateways keep them and retry"}});
  } else {
    log(LogLevel::debug, "batch_write_failed", {{"device", batch.device}, {"seq", batch.seq}, {"reason", error}});
  }
  release(context, batch, gateway_id, epoch, error);
}

// The event is written once space is back: the commit that ended the period just proved it.
void storageRecovered(Context& context, const StorageHealth::Period& period) {
  log(LogLevel::info, "storage_recovered",
      {{"failed_batches", period.failed_batches}, {"since_ns", period.since_ns}, {"reason", period.first_reason}});
  const nlohmann::json detail{{"failed_batches", period.failed_batches}, {"since_ns", period.since_ns},
                              {"until_ns", period.until_ns}, {"reason", period.first_reason},
                              {"message", "batch writes failed; the gateways kept those batches and sent them again"}};
  const auto t = period.since_ns;
  context.writer.tryPush({[detail, t](Store& db) { db.insertEvent(std::nullopt, "storage_failed", detail, t); },
                          nullptr});
}

// After the writer: the ledger settles the reservation, then the gateway holding the device gets the ack.
void settle(Context& context, const pj::MeasurementBatch& batch, const std::string& gateway_id,
            const BatchOutcome& outcome, uint64_t epoch, bool ok, const std::string& error) {
  if (ok && outcome.gap) {
    // Behind a batch that failed: released by that failure, resent in order.
    release(context, batch, gateway_id, epoch, "a batch before it was not stored");
    return;
  }
  if (!ok && error == kNotQueued) {
    release(context, batch, gateway_id, epoch, error);
    return;
  }
  if (!ok) {
    storageFailed(context, batch, gateway_id, epoch, error);
    return;
  }
  if (auto ended = context.storage.committed(nowNs())) storageRecovered(context, *ended);
  if (outcome.duplicate_batch) {
    ++context.metrics.duplicate_batches;
  } else {
    ++context.metrics.batches;
  }
  context.metrics.rows += static_cast<uint64_t>(outcome.inserted);
  context.metrics.duplicate_rows += static_cast<uint64_t>(outcome.duplicates);
  if (outcome.lost_before > 0) {
    log(LogLevel::warn, "batches_lost",
        {{"device", batch.device}, {"gateway", gateway_id}, {"seq", batch.seq}, {"lost_batches", outcome.lost_before},
         {"detail", "the first batch of this gateway's stream for the device that this database holds; the ones "
                    "before it were acknowledged by a database that no longer has them"}});
  }
  const uint64_t ack = context.hub->ledger.committed({batch.device, gateway_id}, batch.seq);
  context.hub->devices.sendToHolder(batch.device, pj::Ack{batch.device, ack});
}

}  // namespace

Writer::Job storeBatch(Context& context, pj::MeasurementBatch batch, const std::string& gateway_id, uint64_t epoch) {
  auto shared = std::make_shared<const pj::MeasurementBatch>(std::move(batch));
  auto outcome = std::make_shared<BatchOutcome>();
  Context* where = &context;
  return {[shared, outcome, gateway_id](Store& db) {
            // A stored batch records its gateway in its own device update; a duplicate's gateway is recorded apart.
            *outcome = db.writeBatch(shared->device, static_cast<int64_t>(shared->seq), shared->samples, nowNs(),
                                     gateway_id);
            if (outcome->duplicate_batch) db.deviceSeen(shared->device, gateway_id, nowNs());
          },
          [where, shared, outcome, gateway_id, epoch](bool ok, const std::string& error) {
            settle(*where, *shared, gateway_id, *outcome, epoch, ok, error);
          }};
}

bool belowDiskReserve(Context& context) {
  const uint64_t reserve = context.config.disk_reserve_bytes;
  const uint64_t free = context.storage.freeBytes();
  const bool below = reserve > 0 && free < reserve;
  if (context.storage.setBelowReserve(below)) {
    log(below ? LogLevel::error : LogLevel::info, below ? "disk_reserve_reached" : "disk_reserve_clear",
        {{"data_dir", context.config.data_dir}, {"free_bytes", free}, {"reserve_bytes", reserve}});
    const auto t = nowNs();
    if (!below) {
      context.writer.tryPush({[free, reserve, t](Store& db) {
                                db.insertEvent(std::nullopt, "storage_reserve_reached",
                                                   {{"free_bytes", free}, {"reserve_bytes", reserve}}, t);
                              },
                              nullptr});
    }
  }
  return below;
}

}  // namespace rams::server::ingest
