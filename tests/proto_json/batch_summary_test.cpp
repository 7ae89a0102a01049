// The summary header of a batch between instances (batch_summary.hpp, proto/README.md §3): exact round trips,
// and every malformed or out-of-range text refused with the part that is wrong.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <limits>

#include "rams/proto/json/batch_summary.hpp"

namespace rams::proto::json {
namespace {

MeasurementBatch batchOf(std::initializer_list<std::pair<std::int64_t, double>> samples, bool last_stationary) {
  MeasurementBatch batch{"RAMS-0001A7", 7, {}};
  for (const auto& [t_ns, angle_rad] : samples) batch.samples.push(t_ns, angle_rad, 1e-4, false, 0.0, 0);
  batch.samples.stationary.back() = last_stationary ? 1 : 0;
  return batch;
}

std::string refusedPart(std::string_view text) {
  const auto parsed = parseSummary(text);
  const auto* error = std::get_if<ParseError>(&parsed);
  if (!error) return "(accepted)";
  EXPECT_NE(error->message.find(error->field), std::string::npos) << error->message;
  return error->field;
}

TEST(BatchSummary, IsTheBatchsCountSpanAndLastSampleAndRoundTripsBitExactly) {
  const double angle = -0.1 + std::nextafter(1.0, 2.0) - 1.0;  // a double no short decimal writes exactly
  const auto batch = batchOf({{1765584000000000000, 0.5}, {1765584000001000000, 0.25}, {1765584000002000000, angle}},
                             true);
  const BatchSummary summary = summarize(batch);
  EXPECT_EQ(summary, (BatchSummary{3, 1765584000000000000, 1765584000002000000, angle, true}));
  const std::string text = serializeSummary(summary);
  const auto parsed = parseSummary(text);
  ASSERT_TRUE(std::holds_alternative<BatchSummary>(parsed)) << text << ": " << std::get<ParseError>(parsed).message;
  EXPECT_EQ(std::get<BatchSummary>(parsed), summary);
  EXPECT_EQ(std::bit_cast<std::uint64_t>(std::get<BatchSummary>(parsed).last_angle_rad), std::bit_cast<std::uint64_t>(angle));
  EXPECT_EQ(serializeSummary(summarize(batchOf({{5, 1.5}}, false))), "1 5 5 1.5 0");
}

TEST(BatchSummary, MalformedOrOutOfRangeTextIsRefusedNamingThePart) {
  EXPECT_EQ(refusedPart("1 5 5 1.5 0"), "(accepted)");
  EXPECT_EQ(refusedPart(""), "summary.count");
  EXPECT_EQ(refusedPart("x 5 5 1.5 0"), "summary.count");
  EXPECT_EQ(refusedPart("-1 5 5 1.5 0"), "summary.count");
  EXPECT_EQ(refusedPart("0 5 5 1.5 0"), "summary.count");
  EXPECT_EQ(refusedPart("4097 5 5 1.5 0"), "summary.count");
  EXPECT_EQ(refusedPart("4096 5 5 1.5 0"), "(accepted)");
  EXPECT_EQ(refusedPart("1  5 5 1.5 0"), "summary.first_t_ns");
  EXPECT_EQ(refusedPart("1 -5 5 1.5 0"), "summary.first_t_ns");
  EXPECT_EQ(refusedPart("1 99999999999999999999 5 1.5 0"), "summary.first_t_ns");
  EXPECT_EQ(refusedPart("2 6 5 1.5 0"), "summary.last_t_ns");
  EXPECT_EQ(refusedPart("1 5 5 nan 0"), "summary.last_angle_rad");
  EXPECT_EQ(refusedPart("1 5 5 inf 0"), "summary.last_angle_rad");
  EXPECT_EQ(refusedPart("1 5 5 1e7 0"), "summary.last_angle_rad");
  EXPECT_EQ(refusedPart("1 5 5 1.5"), "summary.last_angle_rad");
  EXPECT_EQ(refusedPart("1 5 5 1.5 2"), "summary.last_stationary");
  EXPECT_EQ(refusedPart("1 5 5 1.5 0 "), "summary.last_stationary");
  EXPECT_EQ(refusedPart("1 5 5 1.5 01x"), "summary.last_stationary");
  EXPECT_EQ(refusedPart(std::string("1 5 5 1.5 0\0", 12)), "summary.last_stationary");
}

}  // namespace
}  // namespace rams::proto::json
