// A directory of the test's own under the system temp directory, removed with everything in it at the end.
#pragma once
#include <filesystem>

namespace rams::server::testing {

class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

}  // namespace rams::server::testing
