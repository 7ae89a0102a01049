#include "imu_csv.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <memory>

namespace rams::ramsctl {
namespace {

std::string_view trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t' || text.back() == '\r')) text.remove_suffix(1);
  return text;
}

std::string quoted(std::string_view text) {
  constexpr std::size_t longest = 40;
  std::string out(1, '\'');  // built by appending: GCC 12 -O3 warns falsely (-Wrestrict) on operator+ here
  out.append(text.substr(0, longest));
  out.append(text.size() > longest ? "...'" : "'");
  return out;
}

}  // namespace

bool ImuCsvParser::fail(std::string message) {
  error_ = "line " + std::to_string(line_number_) + ": " + std::move(message);
  return false;
}

bool ImuCsvParser::feed(std::string_view chunk) {
  if (!error_.empty()) return false;
  if (!carry_.empty()) {
    const auto newline = chunk.find('\n');
    if (newline == std::string_view::npos) {
      carry_.append(chunk);
      return true;
    }
    carry_.append(chunk.substr(0, newline));
    chunk.remove_prefix(newline + 1);
    std::string line = std::move(carry_);
    carry_.clear();
    if (!parseLine(line)) return false;
  }
  while (true) {
    const auto newline = chunk.find('\n');
    if (newline == std::string_view::npos) break;
    if (!parseLine(chunk.substr(0, newline))) return false;
    chunk.remove_prefix(newline + 1);
  }
  carry_.assign(chunk);
  return true;
}

bool ImuCsvParser::finish() {
  if (!error_.empty()) return false;
  if (!carry_.empty()) {
    std::string line = std::move(carry_);
    carry_.clear();
    if (!parseLine(line)) return false;
  }
  if (!header_seen_) {
    error_ = "input is empty: expected the header line 't,ax,ay,az,gx,gy,gz'";
    return false;
  }
  if (samples_.empty()) return fail("no samples after the header");
  return true;
}

bool ImuCsvParser::parseHeader(std::string_view line) {
  column_of_.fill(SIZE_MAX);
  column_count_ = 0;
  while (true) {
    const auto comma = line.find(',');
    const std::string_view name = trim(line.substr(0, comma));
    for (std::size_t i = 0; i < required_columns_.size(); ++i) {
      if (name != required_columns_[i]) continue;
      if (column_of_[i] != SIZE_MAX) return fail("column '" + std::string(name) + "' appears twice in the header");
      column_of_[i] = column_count_;
    }
    ++column_count_;
    if (comma == std::string_view::npos) break;
    line.remove_prefix(comma + 1);
  }
  for (std::size_t i = 0; i < required_columns_.size(); ++i) {
    if (column_of_[i] == SIZE_MAX)
      return fail("missing column '" + std::string(required_columns_[i]) +
                  "' in the header (need t,ax,ay,az,gx,gy,gz: s, m/s², rad/s)");
  }
  value_of_column_.assign(column_count_, -1);
  for (std::size_t i = 0; i < required_columns_.size(); ++i) value_of_column_[column_of_[i]] = static_cast<int>(i);
  header_seen_ = true;
  return true;
}

bool ImuCsvParser::parseLine(std::string_view line) {
  ++line_number_;
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (trim(line).empty()) return true;  // blank lines carry nothing
  if (!header_seen_) {
    if (line_number_ == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);  // UTF-8 BOM
    return parseHeader(line);
  }
  std::array<double, 7> values{};
  std::size_t column = 0;
  const char* cursor = line.data();
  const char* const end = line.data() + line.size();
  while (true) {
    const char* field_end = cursor;
    while (field_end != end && *field_end != ',') ++field_end;
    if (column >= column_count_) {
      return fail("expected " + std::to_string(column_count_) + " fields like the header, found more");
    }
    const int target = value_of_column_[column];
    if (target >= 0) {
      const auto i = static_cast<std::size_t>(target);
      const std::string_view field = trim(std::string_view(cursor, static_cast<std::size_t>(field_end - cursor)));
      const char* first = field.data();
      const char* last = field.data() + field.size();
      if (first != last && *first == '+') ++first;
      double value = 0;
      const auto result = std::from_chars(first, last, value);
      if (field.empty()) return fail("column '" + std::string(required_columns_[i]) + "' is empty");
      if (result.ec != std::errc{} || result.ptr != last)
        return fail("column '" + std::string(required_columns_[i]) + "': " + quoted(field) + " is not a number");
      if (!std::isfinite(value))
        return fail("column '" + std::string(required_columns_[i]) + "': " + quoted(field) +
                    " is not a finite number");
      values[i] = value;
    }
    ++column;
    if (field_end == end) break;
    cursor = field_end + 1;
  }
  if (column != column_count_) {
    return fail("expected " + std::to_string(column_count_) + " fields like the header, found " +
                std::to_string(column));
  }
  if (!samples_.empty() && !(values[0] > samples_.back().t)) {
    char message[160];
    std::snprintf(message, sizeof message, "time %.9g s is not after the previous sample's %.9g s", values[0],
                  samples_.back().t);
    return fail(message);
  }
  core::ImuSample<double>& sample = samples_.emplace_back();
  sample.t = values[0];
  sample.accel = {values[1], values[2], values[3]};
  sample.gyro = {values[4], values[5], values[6]};
  return true;
}

host::Result<std::vector<core::ImuSample<double>>> readImuCsvFile(const std::string& path) {
  const std::unique_ptr<std::FILE, int (*)(std::FILE*)> file(std::fopen(path.c_str(), "rb"), &std::fclose);
  if (!file) return host::Error{path + ": cannot open for reading"};
  std::vector<core::ImuSample<double>> samples;
  ImuCsvParser parser(samples);
  std::vector<char> buffer(1 << 20);
  while (true) {
    const std::size_t got = std::fread(buffer.data(), 1, buffer.size(), file.get());
    if (got > 0 && !parser.feed(std::string_view(buffer.data(), got))) break;
    if (got < buffer.size()) {
      if (std::ferror(file.get())) return host::Error{path + ": read error"};
      if (parser.finish()) return samples;
      break;
    }
  }
  return host::Error{path + ": " + parser.error()};
}

}  // namespace rams::ramsctl
