#pragma once
// An output file that appears complete or not at all: written to "<path>.tmp-<pid>" and renamed over
// <path> by commit(); destroyed without commit() it removes the temporary file.
#include <cstdio>
#include <string>
#include <string_view>

namespace rams::ramsctl {

class AtomicOutputFile {
 public:
  explicit AtomicOutputFile(std::string path);
  ~AtomicOutputFile();
  AtomicOutputFile(const AtomicOutputFile&) = delete;
  AtomicOutputFile& operator=(const AtomicOutputFile&) = delete;

  bool isOpen() const { return file_ != nullptr; }
  void write(std::string_view text);
  // Flushes, closes and renames; false (and the temporary removed) if any write failed.
  bool commit();
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::string temporary_;
  std::FILE* file_ = nullptr;
  bool failed_ = false;
};

}  // namespace rams::ramsctl
