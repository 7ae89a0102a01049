#include "ingest_ledger.hpp"

#include <algorithm>

namespace rams::server {

void IngestLedger::seed(const std::string& serial, uint64_t committed_seq) {
  std::lock_guard lock(mutex_);
  sequences_[serial] = Sequence{committed_seq, committed_seq};
}

void IngestLedger::catchUp(const std::string& serial, uint64_t committed_seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[serial];
  if (committed_seq <= state.committed || state.accepted != state.committed) return;
  state.committed = state.accepted = committed_seq;
}

IngestLedger::Decision IngestLedger::admit(const std::string& serial, uint64_t seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[serial];
  Decision decision{Admission::accept, state.committed, state.epoch};
  if (seq <= state.committed) {
    decision.admission = Admission::already_committed;
  } else if (seq <= state.accepted) {
    decision.admission = Admission::in_flight;
  } else if (seq - state.committed > max_seq_ahead_) {
    decision.admission = Admission::too_far;
  } else if (seq != state.accepted + 1) {
    decision.admission = Admission::gap;
  } else {
    state.accepted = seq;
  }
  return decision;
}

uint64_t IngestLedger::committed(const std::string& serial, uint64_t seq) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[serial];
  // The store commits a device's batches only in seq order, one step at a time, so seq is contiguous here.
  state.committed = std::max(state.committed, seq);
  state.accepted = std::max(state.accepted, state.committed);
  return state.committed;
}

std::optional<uint64_t> IngestLedger::failed(const std::string& serial, uint64_t epoch) {
  std::lock_guard lock(mutex_);
  auto& state = sequences_[serial];
  if (epoch != state.epoch) return std::nullopt;
  // The batches reserved after this one will reach the store after a missing seq and be refused there too.
  ++state.epoch;
  state.accepted = state.committed;
  return state.committed;
}

uint64_t IngestLedger::committedSeq(const std::string& serial) {
  std::lock_guard lock(mutex_);
  const auto it = sequences_.find(serial);
  return it == sequences_.end() ? 0 : it->second.committed;
}

}  // namespace rams::server
