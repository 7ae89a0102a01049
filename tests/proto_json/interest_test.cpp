// What an instance announces its browsers watch (interest.hpp, proto/README.md §3): the committed vectors
// (proto/vectors/nats/interest.json) read as they say, every refusal names its part, and the name bound holds.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "rams/proto/json/interest.hpp"
#include "test_files.hpp"

namespace rams::proto::json {
namespace {

nlohmann::json vectors() {
  return nlohmann::json::parse(test::readFile(test::sourcePath("proto/vectors/nats/interest.json")));
}

TEST(Interest, TheCommittedVectorsReadAsTheySay) {
  const auto all = vectors();
  ASSERT_GE(all["accepted"].size(), 4u);
  ASSERT_GE(all["refused"].size(), 10u);
  for (const auto& vector : all["accepted"]) {
    const std::string text = vector["text"];
    const auto parsed = parseInterest(text);
    ASSERT_TRUE(std::holds_alternative<Interest>(parsed)) << '"' << text << "\": " << std::get<ParseError>(parsed).message;
    EXPECT_EQ(serializeInterest(std::get<Interest>(parsed)), vector["reads_as"].get<std::string>()) << text;
  }
  for (const auto& vector : all["refused"]) {
    const std::string text = vector["text"];
    const auto parsed = parseInterest(text);
    const auto* error = std::get_if<ParseError>(&parsed);
    ASSERT_NE(error, nullptr) << '"' << text << "\" was accepted";
    EXPECT_EQ(error->field, vector["part"].get<std::string>()) << text;
    EXPECT_EQ(error->message.rfind(error->field + ": ", 0), 0u) << error->message;
  }
}

TEST(Interest, WantsItsDevicesOrEveryDeviceAndRoundTrips) {
  const Interest some{false, {"RAMS-1", "RAMS-3"}};
  EXPECT_TRUE(some.wants("RAMS-1"));
  EXPECT_TRUE(some.wants("RAMS-3"));
  EXPECT_FALSE(some.wants("RAMS-2"));
  EXPECT_FALSE(some.empty());
  EXPECT_TRUE(Interest{}.empty());
  EXPECT_FALSE(Interest{}.wants("RAMS-1"));
  EXPECT_TRUE((Interest{true, {}}.wants("anything")));
  for (const auto& interest : {some, Interest{}, Interest{true, {}}}) {
    const auto parsed = parseInterest(serializeInterest(interest));
    ASSERT_TRUE(std::holds_alternative<Interest>(parsed));
    EXPECT_EQ(std::get<Interest>(parsed), interest);
  }
}

TEST(Interest, AtMostTheBoundOfNamesIsAccepted) {
  std::string text;
  for (size_t i = 0; i < kMaxInterestNames; ++i) text += (i ? " D" : "D") + std::to_string(i);
  const auto at_bound = parseInterest(text);
  ASSERT_TRUE(std::holds_alternative<Interest>(at_bound)) << std::get<ParseError>(at_bound).message;
  EXPECT_EQ(std::get<Interest>(at_bound).devices.size(), kMaxInterestNames);
  const auto over = parseInterest(text + " E");
  ASSERT_TRUE(std::holds_alternative<ParseError>(over));
  EXPECT_EQ(std::get<ParseError>(over).code, ErrorCode::out_of_range);
  EXPECT_NE(std::get<ParseError>(over).message.find(std::to_string(kMaxInterestNames)), std::string::npos);
}

}  // namespace
}  // namespace rams::proto::json
