// Every golden vector parses to the expected struct and serializes back to exactly the same text;
// every invalid vector gives its expected error code and field.
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

#include "rams/proto/json/codec.hpp"
#include "test_files.hpp"

namespace rams::proto::json {
namespace {

using test::filesIn;
using test::readFile;
using test::readVector;
using test::sourcePath;

constexpr std::int64_t kT0 = 1765584000000000000;  // 2025-12-13T00:00:00Z in UTC ns

Live liveExample() {
  Live live;
  live.batches.push_back({"RAMS-0001A7", 20, {}});
  live.batches[0].samples.push(kT0, 0.1745329, 0.00012, true, -0.00021, 3);
  live.batches[0].samples.push(kT0 + 20000000, 0.1745412, 0.00012, true, -0.00021, 3);
  live.batches.push_back({"RAMS-0001B2", 1, {}});
  live.batches[1].samples.push(kT0 + 15000000, -0.5, 0.0003, false, 0.000015, 1);
  return live;
}

// The structs the golden vectors must decode to: written independently of the files.
std::map<std::string, Message> expectedMessages() {
  std::map<std::string, Message> expected;
  expected["gateway_hello"] =
      GatewayHello{"hangar-3-gw1", "k7Qx2vR9pLm4sT8wYz1bN6cF", "rams-gateway 0.1.0", 1, 1};
  expected["welcome"] = Welcome{1, 1, 1, kT0 + 123456789, {{"RAMS-0001A7", 41}, {"RAMS-0001B2", 7}}};
  using Vector = std::array<double, 3>;
  expected["device_hello"] = DeviceHello{"RAMS-0001A7",        "0.1.0+g1a2b3c4",        237, 15, 1000.0, 100.0, false,
                                         Vector{0.6, 0.0, 0.8}, Vector{0.01, -0.02, 0.3}, Vector{1.2, -0.35, 9.72},
                                         kT0,           true,  true, false, ZeroSource::remote};
  expected["device_hello_uncalibrated"] = DeviceHello{
      "RAMS-0001B2", "0.1.0", 237, 15, 1000.0, 1000.0, true, std::nullopt, std::nullopt, std::nullopt, kT0 + 5, false, false, false, ZeroSource::unknown};
  MeasurementBatch batch{"RAMS-0001A7", 42, {}};
  batch.samples.push(kT0, 0.1745329, 0.00012, true, -0.00021, 3);
  batch.samples.push(kT0 + 10000000, 0.1745412, 0.00012, true, -0.00021, 3);
  batch.samples.push(kT0 + 20000000, -0.0031, 0.00013, false, -0.000205, 1);
  batch.samples.push(kT0 + 30000000, 3.14159, 0.0002, false, 1.5e-05, 65535);
  expected["measurement_batch"] = batch;
  expected["measurement_batch_empty"] = MeasurementBatch{"RAMS-0001A7", 1, {}};
  expected["ack"] = Ack{"RAMS-0001A7", 42};
  expected["device_status"] =
      DeviceStatus{"RAMS-0001A7", LinkState::up, LinkStats{120034, 2, 0, 1, 0, 0, 3, 1, 37}, kT0 + 60000000000};
  expected["calibration_progress"] = CalibrationProgress{"RAMS-0001A7", "cmd-17", 2, 3, true, true, kT0 + 1000};
  expected["calibration_result"] =
      CalibrationResult{"RAMS-0001A7", "cmd-17", true, "none", 8, {0.6, 0.0, 0.8}, {0.01, -0.02, 0.3},
                        AxisQuality{0.0021, 0.61, 0.9273, 0.0035, 0.00087, 3}, kT0 + 2000, CalibrationState::applied, false, {}, {}, ZeroAction::kept};
  expected["calibration_result_proposed_weak"] = CalibrationResult{
      "RAMS-0001A7", "cmd-23", true, "none", 18, {0.0, 0.7071, 0.7071}, {0.0, 0.0, 0.0},
      AxisQuality{0.004, 0.7, 0.7854, -1.0, 0.017453, 2}, kT0 + 4000, CalibrationState::proposed, true,
      {"gyro_axis_used", "positions_merged"},
      {"the gyroscope axis was used because the stops did not fix the axis; hold three stops at least 10 degrees apart",
       "two of the stops were only 5 degrees apart and were merged; hold positions at least 10 degrees apart"},
      ZeroAction::set_at_first_position};
  expected["command_accept_calibration"] =
      Command{"cmd-24", "RAMS-0001A7", CommandKind::accept_calibration,
              nlohmann::json{{"accept_weak", true}, {"reset_zero", false}}, 5000};
  expected["command_discard_calibration"] =
      Command{"cmd-25", "RAMS-0001A7", CommandKind::discard_calibration, nlohmann::json::object(), 5000};
  expected["command_set_config_invert"] =
      Command{"cmd-26", "RAMS-0001A7", CommandKind::set_config, nlohmann::json{{"invert", true}}, 5000};
  expected["event_dropped"] =
      Event{"RAMS-0001A7", EventKind::measurements_dropped, "outbox_full", true, 12000,
            "outbox reached 1073741824 bytes; oldest measurements dropped", kT0 + 5000};
  expected["event_batches_lost"] =
      Event{"RAMS-0001A7", EventKind::batches_lost, "not_in_server_database", true, 4,
            "batches 38..41 were acknowledged, but the server's database does not hold them: sent again empty",
            kT0 + 6000};
  expected["command_set_axis"] =
      Command{"cmd-18", "RAMS-0001A7", CommandKind::set_axis,
              nlohmann::json{{"axis", {0.6, 0, 0.8}}, {"centre_mps2", {0, 0, 0}}}, 5000};
  expected["command_zero"] = Command{"cmd-20", "RAMS-0001A7", CommandKind::zero, nlohmann::json::object(), 1000};
  expected["command_result_timed_out"] = CommandResult{"cmd-19", "RAMS-0001A7", CommandState::timed_out,
                                                       "no_response", "device did not answer within 5000 ms"};
  expected["error"] = Error{ErrorCode::count_mismatch, "angle_rad: has 3 entries but count is 4", "angle_rad",
                            "measurement_batch", 1, 1};
  expected["subscribe"] = Subscribe{{"RAMS-0001A7", "RAMS-0001B2"}, 50.0};
  expected["unsubscribe"] = Unsubscribe{{"RAMS-0001B2"}};
  expected["live"] = liveExample();
  expected["device_update"] = DeviceUpdate{"RAMS-0001A7",  "left elevator", "hangar-3-gw1",
                                           LinkState::up,  kT0 + 60000000000, "0.1.0+g1a2b3c4",
                                           std::array<double, 3>{0.6, 0.0, 0.8}};
  expected["command_update"] =
      CommandUpdate{"cmd-17", "RAMS-0001A7", CommandKind::calibrate, CommandPhase::sent, "", "", kT0 + 7000};
  return expected;
}

std::string describe(const ParseResult& result) {
  if (const auto* error = std::get_if<ParseError>(&result)) {
    return std::string("error ") + name(error->code) + " at '" + error->field + "': " + error->message;
  }
  return std::string("message ") + typeName(std::get<Message>(result));
}

TEST(GoldenVectors, EveryValidVectorRoundTripsToTheSameText) {
  const auto files = filesIn("proto/vectors/json/valid", ".json");
  ASSERT_GE(files.size(), 17u);
  for (const auto& file : files) {
    SCOPED_TRACE(file.filename().string());
    const std::string text = readVector(file);
    const ParseResult result = parseMessage(text);
    ASSERT_TRUE(std::holds_alternative<Message>(result)) << describe(result);
    EXPECT_EQ(serialize(std::get<Message>(result)), text);
  }
}

TEST(GoldenVectors, EveryMessageTypeHasAValidVector) {
  std::set<std::string> types;
  for (const auto& file : filesIn("proto/vectors/json/valid", ".json")) {
    const ParseResult result = parseMessage(readVector(file));
    if (const auto* message = std::get_if<Message>(&result)) types.insert(typeName(*message));
  }
  EXPECT_EQ(types.size(), std::variant_size_v<Message>);
}

TEST(GoldenVectors, VectorsDecodeToTheExpectedStructs) {
  for (const auto& [stem, message] : expectedMessages()) {
    SCOPED_TRACE(stem);
    const std::string text = readVector(sourcePath("proto/vectors/json/valid/" + stem + ".json"));
    const ParseResult result = parseMessage(text);
    ASSERT_TRUE(std::holds_alternative<Message>(result)) << describe(result);
    EXPECT_TRUE(std::get<Message>(result) == message) << text;
    EXPECT_EQ(serialize(message), text);
  }
}

// The server serializes each device's entry once and shares it among browsers: the assembled text is the message's.
TEST(GoldenVectors, LiveAssembledFromEntriesIsTheSerializedMessage) {
  const Live live = liveExample();
  std::vector<std::string> entries(live.batches.size());
  std::vector<const std::string*> pointers;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    serializeTo(entries[i], live.batches[i]);
    pointers.push_back(&entries[i]);
  }
  std::string assembled;
  serializeLiveTo(assembled, pointers);
  EXPECT_EQ(assembled, serialize(live));
  EXPECT_EQ(assembled, readVector(sourcePath("proto/vectors/json/valid/live.json")));
}

TEST(GoldenVectors, EquivalentSpellingsDecodeLikeTheCanonicalVector) {
  const auto files = filesIn("proto/vectors/json/equivalent", ".json");
  ASSERT_FALSE(files.empty());
  for (const auto& file : files) {
    SCOPED_TRACE(file.filename().string());
    const std::string stem = file.stem().string();
    const std::string canonical_stem = stem.substr(0, stem.find("--"));
    const std::string canonical = readVector(sourcePath("proto/vectors/json/valid/" + canonical_stem + ".json"));
    const ParseResult result = parseMessage(readFile(file));
    ASSERT_TRUE(std::holds_alternative<Message>(result)) << describe(result);
    EXPECT_EQ(serialize(std::get<Message>(result)), canonical);
  }
}

TEST(GoldenVectors, EveryInvalidVectorGivesItsExpectedError) {
  const std::string manifest = readFile(sourcePath("proto/vectors/json/invalid/expected.tsv"));
  std::istringstream lines(manifest);
  std::string line;
  std::set<std::string> listed;
  while (std::getline(lines, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::string file, code, field;
    std::getline(fields, file, '\t');
    std::getline(fields, code, '\t');
    std::getline(fields, field, '\t');
    SCOPED_TRACE(file);
    listed.insert(file);
    ErrorCode expected_code{};
    ASSERT_TRUE(fromName(code, expected_code)) << code;
    const ParseResult result = parseMessage(readFile(sourcePath("proto/vectors/json/invalid/" + file)));
    const auto* error = std::get_if<ParseError>(&result);
    ASSERT_NE(error, nullptr) << "accepted";
    EXPECT_EQ(name(error->code), code) << error->message;
    EXPECT_EQ(error->field, field) << error->message;
    EXPECT_FALSE(error->message.empty());
    if (!field.empty()) {
      EXPECT_NE(error->message.find(field), std::string::npos) << error->message;
    }
  }
  for (const auto& file : filesIn("proto/vectors/json/invalid", ".json")) {
    EXPECT_TRUE(listed.count(file.filename().string())) << file << " has no line in expected.tsv";
  }
  EXPECT_GE(listed.size(), 40u);
}

}  // namespace
}  // namespace rams::proto::json
