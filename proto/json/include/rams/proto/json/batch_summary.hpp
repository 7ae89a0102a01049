#pragma once
// What an instance needs of another instance's measurement_batch when none of its browsers watches the device:
// the sample count, the first and last sample times (the live rate estimate) and the last sample (the device's
// live status). Sent beside the batch as one header of its NATS message (proto/README.md §3, Rams-Batch-Summary),
// so that the receiver parses the batch only when a browser of its own wants the samples.
// Text: "<count> <first_t_ns> <last_t_ns> <last_angle_rad> <last_stationary>", decimal, one space apart, the angle
// in its shortest round-trip form; checked on receipt against the bounds the batch's own columns have.
#include <cstdint>
#include <string>
#include <string_view>
#include <variant>

#include "rams/proto/json/codec.hpp"

namespace rams::proto::json {

struct BatchSummary {
  std::uint64_t count = 0;      // samples in the batch, 1..Limits::max_samples_per_batch
  std::int64_t first_t_ns = 0;  // UTC ns of the first sample
  std::int64_t last_t_ns = 0;   // UTC ns of the last sample (>= first_t_ns)
  double last_angle_rad = 0;    // the last sample's angle
  bool last_stationary = false;
  bool operator==(const BatchSummary&) const = default;
};

// The summary of a batch of at least one sample.
BatchSummary summarize(const MeasurementBatch& batch);
std::string serializeSummary(const BatchSummary& summary);
// Hostile text: a ParseError naming the part that is wrong (field "summary.<part>"), never an exception.
std::variant<ParseError, BatchSummary> parseSummary(std::string_view text, const Limits& limits = {}) noexcept;

}  // namespace rams::proto::json
