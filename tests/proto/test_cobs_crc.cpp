#include <gtest/gtest.h>

#include <vector>

#include "rams/proto/frame_codec.hpp"

using namespace rams::proto;

namespace {

std::vector<uint8_t> encode(const std::vector<uint8_t>& data) {
  std::vector<uint8_t> out(cobsMaxEncodedSize(data.size()));
  const size_t n = cobsEncode(data.data(), data.size(), out.data(), out.size());
  out.resize(n);
  return out;
}

std::vector<uint8_t> sequence(uint8_t first, size_t count) {
  std::vector<uint8_t> bytes;
  for (size_t i = 0; i < count; ++i) bytes.push_back(static_cast<uint8_t>(first + i));
  return bytes;
}

}  // namespace

TEST(Crc32c, StandardCheckValue) {
  const uint8_t text[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(crc32c(text, sizeof text), 0xE3069283u);
  EXPECT_EQ(crc32c(nullptr, 0), 0x00000000u);
}

TEST(Crc32c, Rfc3720Vectors) {  // iSCSI (RFC 3720 B.4): 32 zero bytes, 32 bytes 0xFF
  std::vector<uint8_t> zeros(32, 0x00), ones(32, 0xFF);
  EXPECT_EQ(crc32c(zeros.data(), zeros.size()), 0x8A9136AAu);
  EXPECT_EQ(crc32c(ones.data(), ones.size()), 0x62A8AB43u);
}

// Examples from the COBS paper / Wikipedia.
TEST(Cobs, KnownEncodings) {
  EXPECT_EQ(encode({}), (std::vector<uint8_t>{0x01}));
  EXPECT_EQ(encode({0x00}), (std::vector<uint8_t>{0x01, 0x01}));
  EXPECT_EQ(encode({0x00, 0x00}), (std::vector<uint8_t>{0x01, 0x01, 0x01}));
  EXPECT_EQ(encode({0x00, 0x11, 0x00}), (std::vector<uint8_t>{0x01, 0x02, 0x11, 0x01}));
  EXPECT_EQ(encode({0x11, 0x22, 0x00, 0x33}), (std::vector<uint8_t>{0x03, 0x11, 0x22, 0x02, 0x33}));
  EXPECT_EQ(encode({0x11, 0x22, 0x33, 0x44}), (std::vector<uint8_t>{0x05, 0x11, 0x22, 0x33, 0x44}));
  EXPECT_EQ(encode({0x11, 0x00, 0x00, 0x00}), (std::vector<uint8_t>{0x02, 0x11, 0x01, 0x01, 0x01}));
}

TEST(Cobs, LongRuns) {
  std::vector<uint8_t> expected = {0xFF};
  const auto run254 = sequence(0x01, 254);  // 01..FE
  expected.insert(expected.end(), run254.begin(), run254.end());
  EXPECT_EQ(encode(run254), expected);

  auto with_zero = sequence(0x00, 255);  // 00..FE
  std::vector<uint8_t> expected_zero = {0x01, 0xFF};
  expected_zero.insert(expected_zero.end(), run254.begin(), run254.end());
  EXPECT_EQ(encode(with_zero), expected_zero);

  auto run255 = sequence(0x01, 255);  // 01..FF
  std::vector<uint8_t> expected255 = {0xFF};
  expected255.insert(expected255.end(), run254.begin(), run254.end());
  expected255.push_back(0x02);
  expected255.push_back(0xFF);
  EXPECT_EQ(encode(run255), expected255);
}

TEST(Cobs, RefusesTooSmallBuffer) {
  const std::vector<uint8_t> data = {0x11, 0x22, 0x33, 0x44};
  uint8_t out[5];
  EXPECT_EQ(cobsEncode(data.data(), data.size(), out, 5), 5u);
  EXPECT_EQ(cobsEncode(data.data(), data.size(), out, 4), 0u);
  EXPECT_EQ(cobsEncode(data.data(), data.size(), out, 0), 0u);
}
