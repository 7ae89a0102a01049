#include "rams/proto/json/batch_summary.hpp"

#include <charconv>
#include <cmath>
#include <limits>

#include "reader.hpp"

namespace rams::proto::json {

namespace {

template <class T>
void append(std::string& out, T value) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

}  // namespace

BatchSummary summarize(const MeasurementBatch& batch) {
  const auto& in = batch.samples;
  const size_t last = in.size() - 1;
  return {in.size(), in.t_ns[0], in.t_ns[last], in.angle_rad[last], in.stationary[last] != 0};
}

std::string serializeSummary(const BatchSummary& summary) {
  std::string out;
  out.reserve(80);
  append(out, summary.count);
  out += ' ';
  append(out, summary.first_t_ns);
  out += ' ';
  append(out, summary.last_t_ns);
  out += ' ';
  append(out, summary.last_angle_rad);
  out += ' ';
  out += summary.last_stationary ? '1' : '0';
  return out;
}

std::variant<ParseError, BatchSummary> parseSummary(std::string_view text, const Limits& limits) noexcept {
  BatchSummary summary;
  const char* at = text.data();
  const char* const end = text.data() + text.size();
  const auto fail = [](ErrorCode code, const char* part, const std::string& why) {
    return ParseError{code, std::string("summary.") + part, std::string("summary.") + part + ": " + why, ""};
  };
  // One decimal field, then one space (or the end, for the last).
  const auto field = [&](const char* part, auto& value, bool last) -> std::string {
    const auto result = std::from_chars(at, end, value);
    if (result.ec != std::errc() || result.ptr == at) return std::string(part);
    at = result.ptr;
    if (last) return at == end ? "" : std::string(part);
    if (at == end || *at != ' ') return std::string(part);
    ++at;
    return "";
  };
  uint8_t stationary = 0;
  for (const auto& bad : {field("count", summary.count, false), field("first_t_ns", summary.first_t_ns, false),
                          field("last_t_ns", summary.last_t_ns, false),
                          field("last_angle_rad", summary.last_angle_rad, false),
                          field("last_stationary", stationary, true)}) {
    if (!bad.empty()) {
      return fail(ErrorCode::wrong_type, bad.c_str(),
                  "not \"<count> <first_t_ns> <last_t_ns> <last_angle_rad> <last_stationary>\" (decimal, one space apart)");
    }
  }
  if (summary.count == 0 || summary.count > limits.max_samples_per_batch) {
    return fail(ErrorCode::out_of_range, "count", "must be in [1, " + std::to_string(limits.max_samples_per_batch) + "]");
  }
  if (summary.first_t_ns < 0) return fail(ErrorCode::out_of_range, "first_t_ns", "must be >= 0");
  if (summary.last_t_ns < summary.first_t_ns) {
    return fail(ErrorCode::invalid_value, "last_t_ns", "must be >= first_t_ns");
  }
  if (!std::isfinite(summary.last_angle_rad) || std::abs(summary.last_angle_rad) > detail::kMaxAngleRad) {
    return fail(ErrorCode::out_of_range, "last_angle_rad",
                "must be a finite number in [" + detail::Reader::formatNumber(-detail::kMaxAngleRad) + ", " +
                    detail::Reader::formatNumber(detail::kMaxAngleRad) + "]");
  }
  if (stationary > 1) return fail(ErrorCode::out_of_range, "last_stationary", "must be 0 or 1");
  summary.last_stationary = stationary == 1;
  return summary;
}

}  // namespace rams::proto::json
