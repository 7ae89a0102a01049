#pragma once
// A fresh, empty directory per test case, named after the process and the test, so parallel ctest runs never share one.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

namespace rams::host::test {

inline std::filesystem::path freshTestDirectory(const std::string& prefix) {
  const auto directory = std::filesystem::temp_directory_path() /
                         (prefix + "-" + std::to_string(::getpid()) + "-" +
                          ::testing::UnitTest::GetInstance()->current_test_info()->name());
  std::filesystem::remove_all(directory);
  std::filesystem::create_directories(directory);
  return directory;
}

}  // namespace rams::host::test
