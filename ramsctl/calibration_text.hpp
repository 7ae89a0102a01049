#pragma once
// Sentences for rams::core CalibrationWarning bits, shared by replay and the field calibrate command.
#include <cstdint>
#include <string>
#include <vector>

#include "rams/core/calibration_types.hpp"

namespace rams::ramsctl {

inline std::vector<std::string> calibrationWarningTexts(std::uint16_t warnings) {
  std::vector<std::string> list;
  if (warnings & core::warning_axis_steep)
    list.push_back("hinge axis steeper than 60° above the horizontal: accuracy is reduced (§6)");
  if (warnings & core::warning_gyro_axis_used)
    list.push_back("the axis comes from the gyroscope because the stationary positions could not give it");
  if (warnings & core::warning_centre_poor)
    list.push_back("positions too clustered to fit the gravity-circle centre: accelerometer bias not estimated");
  if (warnings & core::warning_gyro_unchecked)
    list.push_back("too little motion to cross-check the axis with the gyroscope");
  if (warnings & core::warning_positions_merged) list.push_back("some stops were at the same position and were merged");
  return list;
}

}  // namespace rams::ramsctl
