#include "ingest_ledger.hpp"

#include <algorithm>

namespace rams::server {

void IngestLedger::catchUp(const BatchStream& stream, uint64_t committed_seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[stream];
  if (committed_seq == 0 || state.accepted != state.committed || committed_seq <= state.committed) return;
  state.started = true;
  state.committed = state.accepted = committed_seq;
}

IngestLedger::Decision IngestLedger::admit(const BatchStream& stream, uint64_t seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[stream];
  Decision decision{Admission::accept, state.committed, state.epoch};
  if (!state.started && seq > 0) {
    state.started = true;
    state.base = seq - 1;
    state.accepted = seq;
  } else if (seq <= state.committed) {
    decision.admission = Admission::already_committed;
  } else if (seq <= state.accepted) {
    decision.admission = Admission::in_flight;
  } else if (seq - std::max(state.committed, state.base) > max_seq_ahead_) {
    decision.admission = Admission::too_far;
  } else if (seq != floor(state) + 1) {
    decision.admission = Admission::gap;
  } else {
    state.accepted = seq;
  }
  return decision;
}

uint64_t IngestLedger::committed(const BatchStream& stream, uint64_t seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[stream];
  // The store commits a stream's batches only in seq order, one step at a time, so seq is contiguous here.
  state.committed = std::max(state.committed, seq);
  state.accepted = std::max(state.accepted, state.committed);
  return state.committed;
}

std::optional<uint64_t> IngestLedger::failed(const BatchStream& stream, uint64_t epoch) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[stream];
  if (epoch != state.epoch) return std::nullopt;
  // The batches reserved after this one will reach the store after a missing seq and be refused there too.
  ++state.epoch;
  state.accepted = state.committed;
  // Nothing of a new stream stored yet: its resent first batch starts it again.
  if (state.committed == 0) state.started = false;
  return state.committed;
}

uint64_t IngestLedger::committedSeq(const BatchStream& stream) {
  std::lock_guard lock(mutex_);
  const auto it = sequences_.find(stream);
  return it == sequences_.end() ? 0 : it->second.committed;
}

}  // namespace rams::server
