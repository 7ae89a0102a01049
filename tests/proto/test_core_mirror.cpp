// The wire enum must keep the numbers of rams::core::CalibrationRejection (README §1.4).
#include <gtest/gtest.h>

#include "rams/core/calibration_types.hpp"
#include "rams/core/types.hpp"
#include "rams/proto/code_names.hpp"
#include "rams/proto/device_messages.hpp"

namespace core = rams::core;
namespace proto = rams::proto;

#define RAMS_SAME(name) \
  static_assert(static_cast<int>(core::CalibrationRejection::name) == static_cast<int>(proto::CalibrationRejectionCode::name))
RAMS_SAME(none);
RAMS_SAME(positions_too_close);
RAMS_SAME(too_few_stationary_samples);
RAMS_SAME(axis_too_steep);
RAMS_SAME(inconsistent_positions);
RAMS_SAME(gyro_disagrees);
RAMS_SAME(cancelled);
RAMS_SAME(too_few_positions);
RAMS_SAME(not_finished);
#undef RAMS_SAME

TEST(ProtoCoreMirror, EveryCoreRejectionHasAWireName) {
  for (int code = 0; code < 256; ++code) {
    const auto core_text = std::string(core::describe(static_cast<core::CalibrationRejection>(code)));
    const auto wire_text = std::string(proto::describe(static_cast<proto::CalibrationRejectionCode>(code)));
    const bool core_knows = core_text != "unknown calibration result";
    const bool wire_knows = wire_text != "unknown calibration rejection code";
    EXPECT_EQ(core_knows, wire_knows) << "code " << code << ": core says '" << core_text << "'";
  }
}

// The warning bits and the weak set, as the device computes them (core) and as hosts read them (proto).
static_assert(core::warning_axis_steep == proto::calibration_warnings::axis_steep);
static_assert(core::warning_gyro_axis_used == proto::calibration_warnings::gyro_axis_used);
static_assert(core::warning_centre_poor == proto::calibration_warnings::centre_poor);
static_assert(core::warning_gyro_unchecked == proto::calibration_warnings::gyro_unchecked);
static_assert(core::warning_positions_merged == proto::calibration_warnings::positions_merged);
static_assert(core::warning_spread_small == proto::calibration_warnings::spread_small);
static_assert(core::warning_axis_uncertain == proto::calibration_warnings::axis_uncertain);
static_assert(core::weak_calibration_warnings == proto::calibration_warnings::weak);

TEST(ProtoCoreMirror, EveryRejectionResultAndFaultCodeHasAName) {
  for (int code = 0; code <= static_cast<int>(proto::CalibrationRejectionCode::not_finished); ++code)
    EXPECT_NE(proto::codeName(static_cast<proto::CalibrationRejectionCode>(code)), nullptr) << code;
  for (int code = 0; code <= static_cast<int>(proto::ResultCode::no_proposal); ++code)
    EXPECT_NE(proto::codeName(static_cast<proto::ResultCode>(code)), nullptr) << code;
  for (int code = 1; code <= static_cast<int>(proto::FaultCode::settings_write_failed); ++code)
    EXPECT_NE(proto::codeName(static_cast<proto::FaultCode>(code)), nullptr) << code;
  EXPECT_EQ(proto::codeName(static_cast<proto::FaultCode>(0)), nullptr);
  EXPECT_EQ(proto::codeName(static_cast<proto::FaultCode>(12)), nullptr);
  // The fallbacks of JSON messages for a newer device's codes.
  EXPECT_STREQ(proto::faultName(static_cast<proto::FaultCode>(200)), "unknown");
  EXPECT_STREQ(proto::resultName(200), "device_error");
  EXPECT_STREQ(proto::rejectionName(proto::CalibrationRejectionCode::too_few_positions), "too_few_positions");
}

// The status bits of a measurement sample, as the engine sets them (core) and as hosts name them (proto).
#define RAMS_SAME_BIT(name) static_assert(static_cast<unsigned>(core::name) == proto::measurement_status::name)
RAMS_SAME_BIT(axis_valid);
RAMS_SAME_BIT(zero_set);
RAMS_SAME_BIT(calibrating);
RAMS_SAME_BIT(slip_suspected);
RAMS_SAME_BIT(saturated);
RAMS_SAME_BIT(gap);
RAMS_SAME_BIT(input_rejected);
RAMS_SAME_BIT(axis_steep);
RAMS_SAME_BIT(gyro_axis_used);
RAMS_SAME_BIT(centre_estimated);
RAMS_SAME_BIT(awaiting_stop);
RAMS_SAME_BIT(step_detected);
RAMS_SAME_BIT(proposal_pending);
RAMS_SAME_BIT(accel_refused);
RAMS_SAME_BIT(zero_rate_refused);
RAMS_SAME_BIT(onset_rolled_back);
#undef RAMS_SAME_BIT

TEST(ProtoCoreMirror, EveryStatusBitHasANameAndASentence) {
  for (int bit = 0; bit < proto::measurement_status::kCount; ++bit) {
    const auto* entry = proto::findBit(proto::kMeasurementStatusBits, static_cast<std::uint16_t>(1u << bit));
    ASSERT_NE(entry, nullptr) << bit;
    EXPECT_GT(std::string(entry->name).size(), 2u) << bit;
    EXPECT_GT(std::string(entry->text).size(), 10u) << bit;
  }
}
