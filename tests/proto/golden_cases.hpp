// The messages behind proto/vectors/frames/*.hex: one case per file, the struct and its header.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "rams/proto/host_codec.hpp"

namespace rams::proto::golden {

struct GoldenCase {
  std::string name;          // file name without .hex
  FrameHeader header;
  host::Message message;
  std::string fields;        // human description written as comments into the file
};

const std::vector<GoldenCase>& goldenCases();
inline void PrintTo(const GoldenCase& golden, std::ostream* out) { *out << golden.name; }  // for gtest

// Hex file text: '#' lines are comments, the rest whitespace-separated byte pairs.
std::vector<uint8_t> parseHex(const std::string& text);
std::string formatHex(const std::vector<uint8_t>& bytes, const GoldenCase& golden);
std::string vectorPath(const std::string& name);   // proto/vectors/frames/<name>.hex in the source tree

}  // namespace rams::proto::golden
