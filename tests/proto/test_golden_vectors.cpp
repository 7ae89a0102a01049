// encode(struct) == file and decode(file) == struct for every proto/vectors/frames/*.hex, and an independent
// re-check of each file's framing (simple COBS decoder, bitwise CRC-32C) so the vectors do not merely echo
// the codec under test.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "golden_cases.hpp"

using namespace rams::proto;
using rams::proto::golden::GoldenCase;

namespace {

std::vector<uint8_t> readVector(const std::string& name) {
  std::ifstream file(golden::vectorPath(name));
  if (!file) throw std::runtime_error("missing golden vector " + golden::vectorPath(name));
  std::stringstream text;
  text << file.rdbuf();
  return golden::parseHex(text.str());
}

uint32_t referenceCrc32c(const std::vector<uint8_t>& data) {
  uint32_t crc = 0xFFFFFFFFu;
  for (uint8_t byte : data) {
    crc ^= byte;
    for (int bit = 0; bit < 8; ++bit) crc = (crc >> 1) ^ (0x82F63B78u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// Plain textbook COBS decoder of one frame without its delimiter.
std::vector<uint8_t> referenceCobsDecode(const std::vector<uint8_t>& in) {
  std::vector<uint8_t> out;
  size_t i = 0;
  while (i < in.size()) {
    const uint8_t code = in[i++];
    if (code == 0) throw std::runtime_error("zero inside COBS data");
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= in.size()) throw std::runtime_error("COBS block runs past the frame");
      out.push_back(in[i++]);
    }
    if (code != 0xFF && i < in.size()) out.push_back(0);
  }
  return out;
}

}  // namespace

class GoldenVector : public ::testing::TestWithParam<GoldenCase> {};

TEST_P(GoldenVector, EncoderProducesTheFile) {
  const GoldenCase& golden = GetParam();
  EXPECT_EQ(rams::host::encodeFrame(golden.header, golden.message), readVector(golden.name));
}

TEST_P(GoldenVector, DecoderReproducesTheStruct) {
  const GoldenCase& golden = GetParam();
  const std::vector<uint8_t> bytes = readVector(golden.name);
  rams::host::StreamDecoder decoder;
  const std::vector<rams::host::Frame> frames = decoder.feed(bytes);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].header.version, kProtocolVersion);
  EXPECT_EQ(frames[0].header.sequence, golden.header.sequence);
  EXPECT_EQ(frames[0].header.device_time_us, golden.header.device_time_us);
  EXPECT_EQ(frames[0].header.type, rams::host::typeOf(golden.message));
  EXPECT_TRUE(frames[0].message == golden.message);
  EXPECT_EQ(decoder.stats().frames, 1u);
  EXPECT_EQ(decoder.stats().dropped_bytes, 0u);
}

TEST_P(GoldenVector, IndependentFramingCheck) {
  const GoldenCase& golden = GetParam();
  std::vector<uint8_t> bytes = readVector(golden.name);
  ASSERT_GE(bytes.size(), 2u);
  ASSERT_EQ(bytes.back(), 0x00) << "a frame ends with its delimiter";
  bytes.pop_back();
  ASSERT_LE(bytes.size() + 1, kMaxFrameSize);
  std::vector<uint8_t> raw = referenceCobsDecode(bytes);
  ASSERT_GE(raw.size(), kHeaderSize + kCrcSize);
  const uint32_t crc = raw[raw.size() - 4] | raw[raw.size() - 3] << 8 | raw[raw.size() - 2] << 16 |
                       static_cast<uint32_t>(raw[raw.size() - 1]) << 24;
  raw.resize(raw.size() - 4);
  EXPECT_EQ(referenceCrc32c(raw), crc);
  EXPECT_EQ(raw[0], 1);
  EXPECT_EQ(raw[1], static_cast<uint8_t>(rams::host::typeOf(golden.message)));
  EXPECT_EQ(raw[2] | raw[3] << 8, golden.header.sequence);
}

INSTANTIATE_TEST_SUITE_P(Frames, GoldenVector, ::testing::ValuesIn(golden::goldenCases()),
                         [](const ::testing::TestParamInfo<GoldenCase>& param_info) { return param_info.param.name; });

TEST(GoldenVectors, EveryMessageTypeHasOne) {
  std::set<MessageType> covered;
  for (const GoldenCase& golden : golden::goldenCases()) covered.insert(rams::host::typeOf(golden.message));
  for (unsigned type = 0; type < 256; ++type) {
    if (isKnownMessageType(static_cast<uint8_t>(type))) {
      EXPECT_TRUE(covered.count(static_cast<MessageType>(type))) << messageTypeName(static_cast<MessageType>(type));
    }
  }
}

TEST(GoldenVectors, NoStrayFiles) {
  std::set<std::string> names;
  for (const GoldenCase& golden : golden::goldenCases()) names.insert(golden.name + ".hex");
  for (const auto& entry : std::filesystem::directory_iterator(RAMS_FRAME_VECTOR_DIR)) {
    if (entry.path().extension() == ".hex") {
      EXPECT_TRUE(names.count(entry.path().filename().string())) << entry.path() << " has no golden case";
    }
  }
}
