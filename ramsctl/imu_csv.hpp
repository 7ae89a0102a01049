#pragma once
// Reader of raw IMU CSV files: header `t,ax,ay,az,gx,gy,gz` (any order, extra columns ignored), seconds, m/s²,
// rad/s in frame B. Everything is checked: a bad file gives one message naming the line and what is wrong.
// Incremental (feed chunks of any size), so files larger than memory-friendly buffers stream through.
#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "rams/core/types.hpp"
#include "rams/host/result.hpp"

namespace rams::ramsctl {

class ImuCsvParser {
 public:
  explicit ImuCsvParser(std::vector<core::ImuSample<double>>& samples) : samples_(samples) {}

  // Parses the complete lines in chunk (a partial last line is kept for the next call). False on the first
  // error; error() then says what and where, and further calls do nothing.
  bool feed(std::string_view chunk);
  // End of input: parses a last line without newline and rejects empty input. False on error.
  bool finish();

  const std::string& error() const { return error_; }
  std::size_t lineNumber() const { return line_number_; }

 private:
  bool parseLine(std::string_view line);
  bool parseHeader(std::string_view line);
  bool fail(std::string message);

  static constexpr std::array<std::string_view, 7> required_columns_{"t", "ax", "ay", "az", "gx", "gy", "gz"};
  std::vector<core::ImuSample<double>>& samples_;
  std::array<std::size_t, 7> column_of_{};  // position in the file of each required column
  std::size_t column_count_ = 0;
  std::vector<int> value_of_column_;        // for each file column: index into required_columns_, or -1
  bool header_seen_ = false;
  std::size_t line_number_ = 0;
  std::string carry_;
  std::string error_;
};

// Reads a whole file; on any error, one naming the file and the line.
host::Result<std::vector<core::ImuSample<double>>> readImuCsvFile(const std::string& path);

}  // namespace rams::ramsctl
