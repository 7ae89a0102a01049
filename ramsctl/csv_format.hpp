#pragma once
// Fast number formatting for CSV output (std::to_chars, no locale).
#include <charconv>
#include <string>

#include "rams/core/types.hpp"

namespace rams::ramsctl {

// Appends value with `digits` significant digits (shortest form that keeps them).
inline void appendNumber(std::string& out, double value, int digits = 10) {
  char buffer[32];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::general, digits);
  out.append(buffer, result.ptr);
}

inline void appendInteger(std::string& out, long long value) {
  char buffer[24];
  const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
  out.append(buffer, result.ptr);
}

// "t,ax,ay,az,gx,gy,gz" of one sample, without the line end (the raw file format of replay).
inline void appendImuFields(std::string& out, const core::ImuSample<double>& sample) {
  appendNumber(out, sample.t, 12);
  for (int i = 0; i < 3; ++i) out.push_back(','), appendNumber(out, sample.accel[i]);
  for (int i = 0; i < 3; ++i) out.push_back(','), appendNumber(out, sample.gyro[i]);
}

}  // namespace rams::ramsctl
