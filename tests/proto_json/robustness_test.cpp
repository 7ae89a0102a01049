// Hostile and extreme input: truncations, mutations, size limits, versions, non-UTF-8 strings, exact
// round trips of full batches. The parser must answer every input with a message or a ParseError.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "rams/proto/json/codec.hpp"
#include "test_files.hpp"

namespace rams::proto::json {
namespace {

using test::filesIn;
using test::readVector;

const ParseError* errorOf(const ParseResult& result) { return std::get_if<ParseError>(&result); }

MeasurementBatch randomBatch(std::mt19937_64& random, std::size_t count) {
  std::uniform_real_distribution<double> angle(-3.2, 3.2), sigma(0, 1e-3), bias(-1e-2, 1e-2);
  MeasurementBatch batch{"RAMS-0001A7", 1 + random() % 1000000, {}};
  std::int64_t t = 1765584000000000000;
  for (std::size_t i = 0; i < count; ++i) {
    t += 1000000 + static_cast<std::int64_t>(random() % 1000);
    batch.samples.push(t, angle(random), sigma(random), random() % 2, bias(random),
                       static_cast<std::uint16_t>(random()));
  }
  return batch;
}

TEST(Robustness, EveryTruncationOfEveryVectorIsRejectedWithAReason) {
  for (const auto& file : filesIn("proto/vectors/json/valid", ".json")) {
    const std::string text = readVector(file);
    for (std::size_t length = 0; length < text.size(); ++length) {
      const ParseResult result = parseMessage(std::string_view(text).substr(0, length));
      const ParseError* error = errorOf(result);
      ASSERT_NE(error, nullptr) << file << " accepted when cut to " << length << " bytes";
      EXPECT_FALSE(error->message.empty());
    }
  }
}

// A deterministic mini-fuzzer that runs in every ctest: byte flips, insertions and deletions.
TEST(Robustness, MutatedVectorsNeverCrashAndWhatIsAcceptedRoundTrips) {
  std::mt19937_64 random(20261213);
  const auto files = filesIn("proto/vectors/json/valid", ".json");
  const std::string alphabet = "{}[]\",:0123456789-+.eE \\utrfnal\x01\xff";
  int accepted = 0;
  for (int round = 0; round < 20000; ++round) {
    std::string text = readVector(files[random() % files.size()]);
    for (int edits = 1 + static_cast<int>(random() % 3); edits > 0 && !text.empty(); --edits) {
      const std::size_t at = random() % text.size();
      const char c = alphabet[random() % alphabet.size()];
      switch (random() % 3) {
        case 0: text[at] = c; break;
        case 1: text.insert(text.begin() + static_cast<std::ptrdiff_t>(at), c); break;
        default: text.erase(at, 1);
      }
    }
    const ParseResult result = parseMessage(text);
    if (const auto* message = std::get_if<Message>(&result)) {
      ++accepted;
      const std::string canonical = serialize(*message);
      const ParseResult again = parseMessage(canonical);
      ASSERT_TRUE(std::holds_alternative<Message>(again)) << text;
      EXPECT_TRUE(std::get<Message>(again) == *message) << text;
    } else {
      EXPECT_FALSE(errorOf(result)->message.empty()) << text;
    }
  }
  EXPECT_GT(accepted, 0);  // some mutations (digits inside numbers) stay valid: the round trip was exercised
}

TEST(Robustness, FullBatchRoundTripsExactly) {
  std::mt19937_64 random(7);
  const MeasurementBatch batch = randomBatch(random, Limits{}.max_samples_per_batch);
  const std::string text = serialize(batch);
  EXPECT_LE(text.size(), Limits{}.max_message_bytes);
  const ParseResult result = parseMessage(text);
  ASSERT_TRUE(std::holds_alternative<Message>(result)) << errorOf(result)->message;
  EXPECT_TRUE(std::get<Message>(result) == Message{batch});  // shortest round-trip doubles: bit exact
}

TEST(Robustness, SampleLimitIsExact) {
  std::mt19937_64 random(8);
  Limits limits;
  limits.max_samples_per_batch = 100;
  EXPECT_TRUE(std::holds_alternative<Message>(parseMessage(serialize(randomBatch(random, 100)), limits)));
  const ParseResult over = parseMessage(serialize(randomBatch(random, 101)), limits);
  ASSERT_NE(errorOf(over), nullptr);
  EXPECT_EQ(errorOf(over)->code, ErrorCode::too_large);
  EXPECT_EQ(errorOf(over)->field, "count");
}

TEST(Robustness, OversizeMessageIsRejectedBeforeParsing) {
  std::string text = R"({"v":1,"type":"ack","device":"D","seq":1,"padding":")";
  text.append(Limits{}.max_message_bytes, 'x');
  text += "\"}";
  const ParseResult result = parseMessage(text);
  ASSERT_NE(errorOf(result), nullptr);
  EXPECT_EQ(errorOf(result)->code, ErrorCode::too_large);
  EXPECT_EQ(errorOf(result)->type, "");  // rejected before anything was read
}

TEST(Robustness, DeepNestingIsRejectedEvenInsideAnIgnoredField) {
  std::string deep = R"({"v":1,"type":"ack","device":"D","seq":1,"x":)";
  deep += std::string(100000, '[') + std::string(100000, ']') + "}";
  const ParseResult result = parseMessage(deep);
  ASSERT_NE(errorOf(result), nullptr);
  EXPECT_EQ(errorOf(result)->code, ErrorCode::too_large);
  // brackets inside strings are not nesting
  const std::string quoted = R"({"v":1,"type":"ack","device":"D","seq":1,"note":"[[[[[[[[[[[["})";
  EXPECT_TRUE(std::holds_alternative<Message>(parseMessage(quoted)));
}

TEST(Robustness, NewerVersionIsRefusedWithTheSupportedRangeButGatewayHelloStillNegotiates) {
  const ParseResult newer = parseMessage(R"({"v":2,"type":"ack","device":"D","seq":1})");
  ASSERT_NE(errorOf(newer), nullptr);
  EXPECT_EQ(errorOf(newer)->code, ErrorCode::unsupported_version);
  EXPECT_NE(errorOf(newer)->message.find("supported 1..1"), std::string::npos) << errorOf(newer)->message;
  const Error reply = toError(*errorOf(newer));
  EXPECT_EQ(reply.code, ErrorCode::unsupported_version);
  EXPECT_EQ(reply.ref, "ack");
  EXPECT_EQ(reply.min_version, kMinProtocolVersion);
  EXPECT_EQ(reply.max_version, kProtocolVersion);

  const ParseResult hello = parseMessage(
      R"({"v":9,"type":"gateway_hello","gateway_id":"g","token":"t","min_version":1,"max_version":9,"new":[1]})");
  ASSERT_TRUE(std::holds_alternative<Message>(hello)) << errorOf(hello)->message;
  const auto& parsed = std::get<GatewayHello>(std::get<Message>(hello));
  EXPECT_EQ(parsed.min_version, 1);
  EXPECT_EQ(parsed.max_version, 9);
}

TEST(Robustness, SerializerAlwaysWritesValidJsonEvenFromBadStrings) {
  // (The device serial must follow the name rule, so the bad bytes travel in the message.)
  Event event{"RAMS-1", EventKind::fault, "gyro_lost", true, 1,
              std::string("RAMS-\xff\xfe\x01\"\\\n bad \xc3 utf-8 \xed\xa0\x80 surrogate, ok \xc3\xa9"), 5};
  const std::string text = serialize(event);
  const ParseResult result = parseMessage(text);
  ASSERT_TRUE(std::holds_alternative<Message>(result)) << text;
  const auto& parsed = std::get<Event>(std::get<Message>(result));
  EXPECT_EQ(parsed.message.rfind("RAMS-\xef\xbf\xbd\xef\xbf\xbd\x01\"\\\n", 0), 0u);  // U+FFFD for each invalid byte
  EXPECT_NE(parsed.message.find("ok \xc3\xa9"), std::string::npos);     // valid UTF-8 kept as is
}

TEST(Robustness, NonFiniteNumbersAreWrittenAsNullAndRefused) {
  MeasurementBatch batch{"D", 1, {}};
  batch.samples.push(1, std::numeric_limits<double>::quiet_NaN(), 0, false, 0, 0);
  const std::string text = serialize(batch);
  EXPECT_NE(text.find("\"angle_rad\":[null]"), std::string::npos) << text;
  const ParseResult result = parseMessage(text);
  ASSERT_NE(errorOf(result), nullptr);
  EXPECT_EQ(errorOf(result)->field, "angle_rad[0]");
}

TEST(Robustness, NumbersAreWrittenLikeJavaScript) {
  const auto written = [](double x) {
    Subscribe subscribe{{"D"}, x};
    const std::string text = serialize(subscribe);
    const std::string key = "\"max_rate_hz\":";
    return text.substr(text.find(key) + key.size(), text.size() - text.find(key) - key.size() - 1);
  };
  EXPECT_EQ(written(0.0), "0");
  EXPECT_EQ(written(50.0), "50");
  EXPECT_EQ(written(0.1), "0.1");
  EXPECT_EQ(written(0.000001), "0.000001");
  EXPECT_EQ(written(1e-7), "1e-7");
  EXPECT_EQ(written(123456.789), "123456.789");
  EXPECT_EQ(written(1e21), "1e+21");
  EXPECT_EQ(written(1e20), "100000000000000000000");
  EXPECT_EQ(written(1.5e300), "1.5e+300");
  EXPECT_EQ(written(5e-324), "5e-324");
}

TEST(Robustness, AppendingSerializationReusesTheBuffer) {
  std::mt19937_64 random(9);
  const MeasurementBatch batch = randomBatch(random, 100);
  std::string buffer;
  serializeTo(buffer, batch);
  const std::string first = buffer;
  buffer.clear();
  const auto capacity = buffer.capacity();
  serializeTo(buffer, batch);
  EXPECT_EQ(buffer, first);
  EXPECT_EQ(buffer.capacity(), capacity);
  EXPECT_EQ(first, serialize(batch));
}

}  // namespace
}  // namespace rams::proto::json
