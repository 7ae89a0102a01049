#pragma once
// Names of the device's binary codes as they appear in JSON messages, logs and ramsctl output.
#include <cstddef>
#include <cstdint>
#include <iterator>

#include "rams/proto/device_messages.hpp"

namespace rams::gateway {

inline const char* resultName(std::uint8_t code) {
  static constexpr const char* names[] = {"ok",   "unknown_command", "malformed",     "invalid_argument",
                                          "busy", "not_calibrated",  "storage_error", "not_supported"};
  return code < std::size(names) ? names[code] : "device_error";
}

inline const char* rejectionName(proto::CalibrationRejectionCode code) {
  static constexpr const char* names[] = {"none",          "positions_too_close",    "too_few_stationary_samples",
                                          "axis_too_steep", "inconsistent_positions", "gyro_disagrees",
                                          "cancelled"};
  const auto index = static_cast<std::size_t>(code);
  return index < std::size(names) ? names[index] : "unknown";
}

inline const char* faultName(proto::FaultCode code) {
  static constexpr const char* names[] = {"unknown",          "accel_lost",     "gyro_lost",
                                          "sample_overrun",   "output_overrun", "watchdog_reset",
                                          "brownout_reset",   "settings_corrupt", "sensor_saturated",
                                          "clock_fault"};
  const auto index = static_cast<std::size_t>(code);
  return index < std::size(names) ? names[index] : "unknown";
}

}  // namespace rams::gateway
