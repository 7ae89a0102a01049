// Exactly-once ingest bookkeeping per (device, seq): which batches are stored, which are on their way to the writer,
// and what a batch that arrives now means. Acks are cumulative: a device's ack is the seq up to which every batch
// is stored (proto/README.md, `ack`). No I/O: ingest.cpp sends what the ledger decides.
#pragma once
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace rams::server {

class IngestLedger {
 public:
  // accept: the next seq after every one reserved; already_committed: ack it again; in_flight: its commit is under
  // way; gap: a seq before it is missing (refused, the ack stays); too_far: more than max_seq_ahead past the last
  // committed, which no honest gateway sends (refused).
  enum class Admission { accept, already_committed, in_flight, gap, too_far };
  struct Decision {
    Admission admission;
    uint64_t committed_seq;  // the device's committed seq when the batch arrived
    uint64_t epoch;          // the reservation's epoch (for failed())
  };

  explicit IngestLedger(uint64_t max_seq_ahead) : max_seq_ahead_(max_seq_ahead) {}

  // At start: what the store already holds for the device.
  void seed(const std::string& serial, uint64_t committed_seq);
  // What the store holds now, read when a gateway connects: another instance on the same database may have stored
  // the device's batches since (the gateway failed over to this one). Moves the device forward only, and only when
  // none of its batches is on its way to the writer here.
  void catchUp(const std::string& serial, uint64_t committed_seq);
  // Decides what to do with a batch; "accept" reserves its sequence number until committed() or failed(), in the
  // device's current epoch (a failure starts a new one).
  Decision admit(const std::string& serial, uint64_t seq);
  // The store committed the batch; returns the seq to acknowledge (every seq up to it is stored).
  uint64_t committed(const std::string& serial, uint64_t seq);
  // The batch was not committed (storage failure, or it followed one that failed): every reservation after the
  // committed seq is released, so that the gateway's resends are accepted in order. Returns the committed seq to
  // report to the gateway; nullopt for a failure from an older epoch, which is one of those released reservations
  // and changes nothing.
  std::optional<uint64_t> failed(const std::string& serial, uint64_t epoch);
  uint64_t committedSeq(const std::string& serial);

 private:
  struct Sequence {
    uint64_t accepted = 0;   // highest seq reserved: committed, or on its way to the writer (all before it too)
    uint64_t committed = 0;  // every seq up to this one is stored
    uint64_t epoch = 0;      // +1 at each failure: reservations made before it are void
  };

  const uint64_t max_seq_ahead_;
  std::mutex mutex_;
  std::map<std::string, Sequence> sequences_;
};

}  // namespace rams::server
