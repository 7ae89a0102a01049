// Exactly-once ingest bookkeeping per (stream, seq): which batches are stored, which are on their way to the writer,
// and what a batch that arrives now means. A stream is one gateway's batches of one device (proto/README.md §2.1,
// "Exactly once"). Acks are cumulative: a stream's ack is the seq up to which every batch is stored. No I/O:
// ingest.cpp sends what the ledger decides.
#pragma once
#include <algorithm>
#include <compare>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>

namespace rams::server {

// Seqs are numbered by the gateway, per device: the same device moved to another gateway (after an admin release)
// starts a stream of its own, whose seq 1 is not the first gateway's seq 1.
struct BatchStream {
  std::string device;
  std::string gateway;
  auto operator<=>(const BatchStream&) const = default;
};

class IngestLedger {
 public:
  // accept: the next seq after every one reserved; already_committed: ack it again; in_flight: its commit is under
  // way; gap: a seq before it is missing (refused, the ack stays); too_far: more than max_seq_ahead past the last
  // committed, which no honest gateway sends (refused).
  enum class Admission { accept, already_committed, in_flight, gap, too_far };
  struct Decision {
    Admission admission;
    uint64_t committed_seq;  // the stream's committed seq when the batch arrived
    uint64_t epoch;          // the reservation's epoch (for failed())
  };

  explicit IngestLedger(uint64_t max_seq_ahead) : max_seq_ahead_(max_seq_ahead) {}

  // What the store holds for the stream, read when its gateway connects (the welcome): the store may have more
  // than this instance saw (another instance on the same database stored the stream's batches: the gateway failed
  // over to this one). Moves the stream forward only, and only when none of its batches is on its way to the
  // writer here.
  void catchUp(const BatchStream& stream, uint64_t committed_seq);
  // Decides what to do with a batch; "accept" reserves its sequence number until committed() or failed(), in the
  // stream's current epoch (a failure starts a new one). A stream the store holds nothing of starts at its first
  // batch, whatever its seq: its gateway sends its oldest batch first, and any before it were acknowledged by a
  // database that no longer has them (the store then records `batches_lost`).
  Decision admit(const BatchStream& stream, uint64_t seq);
  // The store committed the batch; returns the seq to acknowledge (every seq up to it is stored).
  uint64_t committed(const BatchStream& stream, uint64_t seq);
  // The batch was not committed (storage failure, or it followed one that failed): every reservation after the
  // committed seq is released, so that the gateway's resends are accepted in order. Returns the committed seq to
  // report to the gateway; nullopt for a failure from an older epoch, which is one of those released reservations
  // and changes nothing.
  std::optional<uint64_t> failed(const BatchStream& stream, uint64_t epoch);
  uint64_t committedSeq(const BatchStream& stream);

 private:
  struct Sequence {
    uint64_t accepted = 0;   // highest seq reserved: committed, or on its way to the writer (all before it too)
    uint64_t committed = 0;  // every seq of the stream up to this one is stored
    uint64_t epoch = 0;      // +1 at each failure: reservations made before it are void
    // The stream's numbering is known: the store holds some of it, or its first batch is on its way.
    bool started = false;
    uint64_t base = 0;  // the seq before the stream's first batch here (0 for a stream from seq 1)
  };
  // Where the next seq is counted from: the last reserved, the last committed, or the stream's start.
  static uint64_t floor(const Sequence& state) { return std::max({state.accepted, state.committed, state.base}); }

  const uint64_t max_seq_ahead_;
  std::mutex mutex_;
  std::map<BatchStream, Sequence> sequences_;
};

}  // namespace rams::server
