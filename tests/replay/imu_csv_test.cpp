// The raw CSV reader: what it accepts, and that every kind of bad input is named with its line.
#include <gtest/gtest.h>

#include "imu_csv.hpp"

namespace rams::ramsctl {
namespace {

struct Parsed {
  bool ok;
  std::string error;
  std::vector<core::ImuSample<double>> samples;
};

Parsed parse(std::string_view text, std::size_t chunk = 1 << 20) {
  Parsed parsed{};
  ImuCsvParser parser(parsed.samples);
  bool ok = true;
  for (std::size_t i = 0; ok && i < text.size(); i += chunk) ok = parser.feed(text.substr(i, chunk));
  parsed.ok = ok && parser.finish();
  parsed.error = parser.error();
  return parsed;
}

constexpr std::string_view good = "t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n0.001,1e-3,-2.5,9.81,0.01,-0.02,+3\n";

TEST(ImuCsv, GivenGoodFileThenEverySampleIsRead) {
  const auto parsed = parse(good);
  ASSERT_TRUE(parsed.ok) << parsed.error;
  ASSERT_EQ(parsed.samples.size(), 2u);
  EXPECT_EQ(parsed.samples[1].t, 0.001);
  EXPECT_EQ(parsed.samples[1].accel, Eigen::Vector3d(1e-3, -2.5, 9.81));
  EXPECT_EQ(parsed.samples[1].gyro, Eigen::Vector3d(0.01, -0.02, 3));
}

TEST(ImuCsv, GivenAnyChunkingThenTheSameSamples) {
  const auto whole = parse(good);
  for (std::size_t chunk : {1u, 2u, 7u, 19u}) {
    const auto pieces = parse(good, chunk);
    ASSERT_TRUE(pieces.ok) << pieces.error;
    ASSERT_EQ(pieces.samples.size(), whole.samples.size());
    for (std::size_t k = 0; k < whole.samples.size(); ++k) EXPECT_EQ(pieces.samples[k].accel, whole.samples[k].accel);
  }
}

TEST(ImuCsv, GivenReorderedAndExtraColumnsCrlfAndNoFinalNewlineThenRead) {
  const auto parsed = parse("\xEF\xBB\xBFgz,truth, t ,ax,ay,az,gx,gy\r\n3,99,0.5,1,2,9,0.1,0.2\r\n4,98,0.6,1,2,9,0.1,0.2");
  ASSERT_TRUE(parsed.ok) << parsed.error;
  ASSERT_EQ(parsed.samples.size(), 2u);
  EXPECT_EQ(parsed.samples[0].t, 0.5);
  EXPECT_EQ(parsed.samples[0].gyro.z(), 3.0);
  EXPECT_EQ(parsed.samples[1].gyro.z(), 4.0);
}

void expectError(std::string_view text, std::string_view expected) {
  const auto parsed = parse(text);
  EXPECT_FALSE(parsed.ok);
  EXPECT_NE(parsed.error.find(expected), std::string::npos) << "error was: " << parsed.error;
}

TEST(ImuCsv, GivenBadInputThenTheMessageNamesLineAndProblem) {
  expectError("", "input is empty");
  expectError("\n\n", "input is empty");
  expectError("t,ax,ay,az,gx,gy,gz\n", "line 1: no samples after the header");
  expectError("t,ax,ay,az,gx,gy\n0,0,0,0,0,0\n", "line 1: missing column 'gz'");
  expectError("t,ax,ax,ay,az,gx,gy,gz\n", "line 1: column 'ax' appears twice");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n0.1,abc,0,9.8,0,0,0\n", "line 3: column 'ax': 'abc' is not a number");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n0.1,1.5x,0,9.8,0,0,0\n", "line 3: column 'ax': '1.5x' is not a number");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0\n0.1,0,0,9.8,nan,0,0\n", "line 3: column 'gx': 'nan' is not a finite number");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,inf\n", "line 2: column 'gz': 'inf' is not a finite number");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0\n", "line 2: expected 7 fields like the header, found 6");
  expectError("t,ax,ay,az,gx,gy,gz\n0,0,0,9.8,0,0,0,1\n", "line 2: expected 7 fields like the header, found more");
  expectError("t,ax,ay,az,gx,gy,gz\n0,,0,9.8,0,0,0\n", "line 2: column 'ax' is empty");
  expectError("t,ax,ay,az,gx,gy,gz\n1,0,0,9.8,0,0,0\n2,0,0,9.8,0,0,0\n2,0,0,9.8,0,0,0\n",
              "line 4: time 2 s is not after the previous sample's 2 s");
  expectError("t,ax,ay,az,gx,gy,gz\n1,0,0,9.8,0,0,0\n\n0.5,0,0,9.8,0,0,0\n", "line 4: time 0.5 s is not after");
}

}  // namespace
}  // namespace rams::ramsctl
