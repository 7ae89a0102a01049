// The gateway's translation of device messages to JSON and of JSON commands to device commands, field by field.
#include <gtest/gtest.h>

#include <cstring>

#include "rams/host/translate.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host {
namespace {

namespace json = proto::json;

proto::TextField textField(const char* text) {
  proto::TextField field{};
  std::memcpy(field.data(), text, std::strlen(text));
  return field;
}

proto::CalibrationResult fit(std::uint16_t warnings, proto::CalibrationState state) {
  proto::CalibrationResult result;
  result.accepted = state == proto::CalibrationState::proposed || state == proto::CalibrationState::applied ? 1 : 0;
  result.state = state;
  result.warnings = warnings;
  result.positions_used = 3;
  result.axis = {0, 0.6f, 0.8f};
  result.axis_sigma_rad = 0.001f;
  return result;
}

// The path of a command's args through the gateway: parsed once (as the uplink's parseMessage does), encoded.
std::variant<json::ParseError, json::CommandArgs> parsed(json::CommandKind kind, const nlohmann::json& args) {
  return json::parseCommandArgs(kind, args);
}

template <class T>
T encoded(json::CommandKind kind, const nlohmann::json& args) {
  const auto arguments = parsed(kind, args);
  if (const auto* error = std::get_if<json::ParseError>(&arguments)) {
    ADD_FAILURE() << "refused: " << error->message;
    return T{};
  }
  const DeviceCommand device = encodeCommand(std::get<json::CommandArgs>(arguments));
  if (!std::holds_alternative<T>(device)) {
    ADD_FAILURE() << "not the expected device command";
    return T{};
  }
  return std::get<T>(device);
}

std::string refusal(json::CommandKind kind, const nlohmann::json& args) {
  const auto arguments = parsed(kind, args);
  const auto* error = std::get_if<json::ParseError>(&arguments);
  return error ? error->message : std::string("(encoded)");
}

TEST(Translate, HelloCarriesInvertProposalCalibratingAndWhoSetTheZero) {
  proto::Hello hello;
  hello.serial_number = textField("RAMS-1");
  hello.flags = proto::hello_flags::axis_valid | proto::hello_flags::zero_valid | proto::hello_flags::inverted |
                proto::hello_flags::proposal_pending;
  hello.zero_source = proto::ZeroSource::field_tool;
  hello.zero_reference = {0.5f, 0.25f, 9.75f};
  const auto out = helloToJson(hello, 42);
  EXPECT_EQ(out.device, "RAMS-1");
  EXPECT_TRUE(out.invert);
  EXPECT_TRUE(out.proposal_pending);
  EXPECT_FALSE(out.calibrating);
  EXPECT_EQ(out.zero_source, json::ZeroSource::field_tool);
  ASSERT_TRUE(out.zero_reference_mps2);
  EXPECT_EQ((*out.zero_reference_mps2)[2], 9.75);
  EXPECT_EQ(out.t_ns, 42);

  hello.flags = proto::hello_flags::calibrating;
  hello.zero_source = static_cast<proto::ZeroSource>(200);  // a newer device's source
  const auto plain = helloToJson(hello, 1);
  EXPECT_FALSE(plain.invert);
  EXPECT_FALSE(plain.proposal_pending);
  EXPECT_TRUE(plain.calibrating);
  EXPECT_EQ(plain.zero_source, json::ZeroSource::unknown);
  EXPECT_FALSE(plain.axis);
  EXPECT_FALSE(plain.zero_reference_mps2);
}

TEST(Translate, WeakResultNamesItsReasonsAndGivesTheProtocolsAdvice) {
  constexpr std::uint16_t kMerged = 1u << 4, kGyro = 1u << 1, kNoCrossCheck = 1u << 3;
  auto out = calibrationResultToJson(fit(kMerged | kGyro | kNoCrossCheck, proto::CalibrationState::proposed));
  EXPECT_EQ(out.state, json::CalibrationState::proposed);
  EXPECT_TRUE(out.accepted);
  EXPECT_EQ(out.reason, "none");
  EXPECT_TRUE(out.weak);
  EXPECT_EQ(out.weak_reasons,
            (std::vector<std::string>{proto::calibrationWarningName(kGyro), proto::calibrationWarningName(kMerged)}));
  // Advice for every warning bit set, weak or not, in the protocol's own words.
  EXPECT_EQ(out.advice, (std::vector<std::string>{proto::describeCalibrationWarning(kGyro),
                                                  proto::describeCalibrationWarning(kNoCrossCheck),
                                                  proto::describeCalibrationWarning(kMerged)}));
  EXPECT_EQ(out.quality.positions_used, 3u);
  // What the gateway writes, a receiver accepts.
  out.device = "RAMS-1";
  EXPECT_TRUE(std::holds_alternative<json::Message>(json::parseMessage(json::serialize(out))));

  const auto sound = calibrationResultToJson(fit(kNoCrossCheck, proto::CalibrationState::proposed));
  EXPECT_FALSE(sound.weak);
  EXPECT_TRUE(sound.weak_reasons.empty());
  EXPECT_EQ(sound.advice.size(), 1u);
}

TEST(Translate, StatesAndTheZeroActionAreRelayedAndAnUnknownStateIsNeverApplied) {
  auto applied = fit(0, proto::CalibrationState::applied);
  applied.zero_action = proto::ZeroAction::set_at_first_position;
  const auto a = calibrationResultToJson(applied);
  EXPECT_EQ(a.state, json::CalibrationState::applied);
  EXPECT_TRUE(a.accepted);
  EXPECT_EQ(a.zero_action, json::ZeroAction::set_at_first_position);
  for (const auto state : {proto::CalibrationState::discarded, proto::CalibrationState::expired}) {
    auto answered = fit(0, state);
    answered.accepted = 1;  // whatever the device says, a discarded or expired axis is not in use
    const auto out = calibrationResultToJson(answered);
    EXPECT_FALSE(out.accepted);
    EXPECT_EQ(out.reason, "none");
    EXPECT_EQ(out.zero_action, json::ZeroAction::kept);
  }
  auto rejected = fit(0, proto::CalibrationState::rejected);
  rejected.reason = proto::CalibrationRejectionCode::positions_too_close;
  EXPECT_EQ(calibrationResultToJson(rejected).reason, "positions_too_close");
  rejected.reason = proto::CalibrationRejectionCode::none;  // inconsistent device: still a rejection, never "none"
  EXPECT_EQ(calibrationResultToJson(rejected).reason, "unknown");

  // A first-version device has no state field: its accepted result was stored and in use.
  auto old_device = fit(0, proto::CalibrationState::rejected);
  old_device.accepted = 1;
  EXPECT_EQ(calibrationResultToJson(old_device).state, json::CalibrationState::applied);

  auto future = fit(0, static_cast<proto::CalibrationState>(9));
  future.accepted = 1;
  EXPECT_EQ(calibrationResultToJson(future).state, json::CalibrationState::proposed);
  future.accepted = 0;
  EXPECT_EQ(calibrationResultToJson(future).state, json::CalibrationState::rejected);
}

TEST(Translate, AcceptAndDiscardAreEncodedAsRemoteRequests) {
  const auto plain = encoded<proto::AcceptCalibration>(json::CommandKind::accept_calibration, nlohmann::json::object());
  EXPECT_EQ(plain.flags, 0);
  EXPECT_EQ(plain.source, proto::ZeroSource::remote);
  const auto anyway = encoded<proto::AcceptCalibration>(
      json::CommandKind::accept_calibration, {{"accept_weak", true}, {"reset_zero", true}});
  EXPECT_EQ(anyway.flags, proto::accept_flags::accept_weak | proto::accept_flags::reset_zero);
  const auto weak_only =
      encoded<proto::AcceptCalibration>(json::CommandKind::accept_calibration, {{"accept_weak", true}});
  EXPECT_EQ(weak_only.flags, proto::accept_flags::accept_weak);
  encoded<proto::DiscardCalibration>(json::CommandKind::discard_calibration, nlohmann::json::object());
  EXPECT_EQ(encoded<proto::SetZero>(json::CommandKind::zero, nlohmann::json::object()).source,
            proto::ZeroSource::remote);
  EXPECT_NE(refusal(json::CommandKind::accept_calibration, {{"accept_weak", "yes"}}).find("accept_weak"),
            std::string::npos);
  EXPECT_NE(refusal(json::CommandKind::accept_calibration, {{"reset_zero", 2}}).find("reset_zero"),
            std::string::npos);
  // 0/1 are flags as well as true/false (proto/README.md, command args).
  EXPECT_EQ(encoded<proto::AcceptCalibration>(json::CommandKind::accept_calibration, {{"reset_zero", 1}}).flags,
            proto::accept_flags::reset_zero);
}

TEST(Translate, RawStreamingIsSetByTrueFalseZeroAndOne) {
  for (const auto& [value, expected] : std::vector<std::pair<nlohmann::json, int>>{
           {true, 1}, {false, 0}, {1, 1}, {0, 0}}) {
    const auto set = encoded<proto::SetConfig>(json::CommandKind::set_config, {{"raw_streaming", value}});
    EXPECT_EQ(set.fields, proto::config_fields::raw_streaming) << value;
    EXPECT_EQ(set.raw_streaming, expected) << value;
  }
  for (const nlohmann::json& bad : {nlohmann::json(2), nlohmann::json(-1), nlohmann::json("true"), nlohmann::json(0.5)}) {
    EXPECT_EQ(refusal(json::CommandKind::set_config, {{"raw_streaming", bad}}),
              "args.raw_streaming: must be true, false, 0 or 1") << bad;
  }
}

TEST(Translate, EverySetConfigFieldGoesWithItsBitAndOutOfRangeNamesTheLimit) {
  const auto set = encoded<proto::SetConfig>(
      json::CommandKind::set_config,
      {{"output_rate_hz", 50}, {"stationary_rate_threshold_radps", 0.02}, {"stationary_accel_variance_m2ps4", 0.01},
       {"min_position_separation_rad", 3.14159}, {"invert", 0}});
  namespace f = proto::config_fields;
  EXPECT_EQ(set.fields, f::output_rate | f::stationary_rate_threshold | f::stationary_accel_variance |
                            f::min_position_separation | f::invert);
  EXPECT_EQ(set.output_rate_hz, 50.0f);
  EXPECT_EQ(set.stationary_rate_threshold_radps, 0.02f);
  EXPECT_EQ(set.stationary_accel_variance_m2ps4, 0.01f);
  EXPECT_EQ(set.min_position_separation_rad, 3.14159f);
  EXPECT_EQ(refusal(json::CommandKind::set_config, {{"min_position_separation_rad", 3.2}}),
            "args.min_position_separation_rad: must be > 0 and <= 3.14159265 rad");
  EXPECT_EQ(refusal(json::CommandKind::set_config, {{"output_rate_hz", 0}}),
            "args.output_rate_hz: must be > 0 and <= 1000000 Hz");
  EXPECT_NE(refusal(json::CommandKind::set_config, nlohmann::json::object()).find("at least one of"), std::string::npos);
  EXPECT_EQ(refusal(json::CommandKind::calibrate, {{"positions_needed", 2}}),
            "args.positions_needed: must be 0 (device default) or at least 3");
  EXPECT_EQ(encoded<proto::StartCalibration>(json::CommandKind::calibrate, {{"positions_needed", 4}}).positions_needed, 4);
}

// Every rejection code the device sends reaches the server by its name, also the last ones (too_few_positions
// was once forwarded as "unknown" by a gateway copy of the names that ended at cancelled).
TEST(Translate, EveryRejectionCodeIsForwardedByItsName) {
  auto rejected = fit(0, proto::CalibrationState::rejected);
  rejected.reason = proto::CalibrationRejectionCode::too_few_positions;
  EXPECT_EQ(calibrationResultToJson(rejected).reason, "too_few_positions");
  rejected.reason = proto::CalibrationRejectionCode::not_finished;
  EXPECT_EQ(calibrationResultToJson(rejected).reason, "not_finished");
  for (unsigned code = 1; code <= static_cast<unsigned>(proto::CalibrationRejectionCode::not_finished); ++code) {
    rejected.reason = static_cast<proto::CalibrationRejectionCode>(code);
    EXPECT_NE(calibrationResultToJson(rejected).reason, "unknown") << code;
  }
}

TEST(Translate, InvertTravelsInSetConfigAndSetAxis) {
  const auto config = encoded<proto::SetConfig>(json::CommandKind::set_config, {{"invert", true}});
  EXPECT_EQ(config.fields, proto::config_fields::invert);
  EXPECT_EQ(config.invert, 1);
  const auto off = encoded<proto::SetConfig>(json::CommandKind::set_config, {{"invert", false}, {"raw_streaming", true}});
  EXPECT_EQ(off.fields, proto::config_fields::invert | proto::config_fields::raw_streaming);
  EXPECT_EQ(off.invert, 0);
  EXPECT_EQ(off.raw_streaming, 1);
  EXPECT_NE(refusal(json::CommandKind::set_config, {{"invert", "on"}}).find("invert"), std::string::npos);
  const auto axis = encoded<proto::SetAxis>(json::CommandKind::set_axis, {{"axis", {0, 0, 1}}, {"invert", true}});
  EXPECT_EQ(axis.invert, 1);
  EXPECT_EQ(encoded<proto::SetAxis>(json::CommandKind::set_axis, {{"axis", {0, 0, 1}}}).invert, 0);
}

TEST(Translate, AngleStepFaultSaysHowBigTheStepWasInDegrees) {
  proto::Fault fault;
  fault.code = proto::FaultCode::angle_step;
  fault.count = 3;
  fault.detail = 17453;  // µrad, about 1 deg
  const std::string message = faultMessage(fault);
  EXPECT_NE(message.find("1.000 deg"), std::string::npos) << message;
  EXPECT_NE(message.find("step 3"), std::string::npos) << message;
}

}  // namespace
}  // namespace rams::host
