// The messages behind proto/vectors/frames/*.hex: one case per file, the struct and its header.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "hex_text.hpp"
#include "rams/host/codec.hpp"

namespace rams::proto::golden {

struct GoldenCase {
  std::string name;          // file name without .hex
  FrameHeader header;
  rams::host::Message message;
  std::string fields;        // human description written as comments into the file
};

const std::vector<GoldenCase>& goldenCases();
inline void PrintTo(const GoldenCase& golden, std::ostream* out) { *out << golden.name; }  // for gtest

// Hex file text (parseHex() in hex_text.hpp): '#' comment lines naming the fields, then the bytes.
std::string formatHex(const std::vector<uint8_t>& bytes, const GoldenCase& golden);
std::string vectorPath(const std::string& name);   // proto/vectors/frames/<name>.hex in the source tree

}  // namespace rams::proto::golden
