#pragma once
// Access to the committed vectors, schemas and README from the tests.
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace rams::proto::json::test {

inline std::filesystem::path sourcePath(const std::string& relative) {
  return std::filesystem::path(RAMS_SOURCE_DIR) / relative;
}

inline std::string readFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// A vector file without its final newline (files end in one; the message itself does not).
inline std::string readVector(const std::filesystem::path& path) {
  std::string text = readFile(path);
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  return text;
}

inline std::vector<std::filesystem::path> filesIn(const std::string& relative_dir, const std::string& extension) {
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(sourcePath(relative_dir))) {
    if (entry.path().extension() == extension) files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  return files;
}

}  // namespace rams::proto::json::test
