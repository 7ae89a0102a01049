// A measurement batch's way from its gateway session to its ack, in one direction:
//   session (gateway_session.hpp) -> ledger (IngestLedger::admit reserves the seq) -> writer (the job made here
//   stores the batch) -> ack (the job's completion settles the reservation in the ledger and answers the gateway
//   now holding the device: an ack up to the committed seq, or an error that asks it to send the rest again).
// Also the storage-health side of ingest: the disk reserve, a failing store and its recovery, each logged and
// stored as an event once per period, not per batch.
#pragma once
#include <string>

#include "context.hpp"
#include "rams/proto/json/messages.hpp"
#include "rams/server/writer.hpp"

namespace rams::server::ingest {

namespace pj = rams::proto::json;

// The error a job gets when its connection closed before the writer took it: not a storage failure.
inline const std::string kNotQueued = "gateway connection closed while the writer queue was full";

// The writer job for a batch the ledger accepted in `epoch`, from gateway_id.
Writer::Job storeBatch(Context& context, pj::MeasurementBatch batch, const std::string& gateway_id, uint64_t epoch);

// Free space below the reserve refuses new batches; logged (and stored as an event when it ends) when that starts
// and ends, not per batch.
bool belowDiskReserve(Context& context);

}  // namespace rams::server::ingest
