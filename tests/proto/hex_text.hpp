// Parses the golden vector text format: '#' lines are comments, the rest whitespace-separated hex byte pairs.
// Header-only so the fuzz build (which has no tests/proto targets) can turn vectors into a seed corpus.
#pragma once

#include <cctype>
#include <cstdint>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace rams::proto::golden {

inline std::vector<uint8_t> parseHex(const std::string& text) {
  std::vector<uint8_t> bytes;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    if (!line.empty() && line[0] == '#') continue;
    std::istringstream words(line);
    std::string word;
    while (words >> word) {
      if (word.size() != 2 || !std::isxdigit(static_cast<unsigned char>(word[0])) ||
          !std::isxdigit(static_cast<unsigned char>(word[1]))) {
        throw std::invalid_argument("not a hex byte: '" + word + "'");
      }
      bytes.push_back(static_cast<uint8_t>(std::stoul(word, nullptr, 16)));
    }
  }
  return bytes;
}

}  // namespace rams::proto::golden
