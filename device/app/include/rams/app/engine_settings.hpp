// How the stored settings and the sensor configuration become angle engine parameters.
#pragma once
#include <cstdint>

#include "rams/app/settings.hpp"
#include "rams/core/angle_engine.hpp"

namespace rams::app {

inline core::AngleEngineParams<float> engineParams(const Settings& settings, uint8_t positions_needed = 0) {
  core::AngleEngineParams<float> params;
  params.sensor.sample_rate = 1000;
  // Ranges the drivers configure (Adxl355Config, Bmi088Config defaults): ADXL355 ±2 g, BMI088 ±500 °/s.
  params.sensor.accel_range = 2.0f * core::standard_gravity<float>;
  params.sensor.gyro_range = core::degrees(500.0f);
  if (settings.stationary_rate_threshold_radps > 0)
    params.robust_zvd.rate_threshold = settings.stationary_rate_threshold_radps;
  if (settings.stationary_accel_variance_m2ps4 > 0)
    params.robust_zvd.accel_variance_threshold = settings.stationary_accel_variance_m2ps4;
  if (settings.min_position_separation_rad > 0)
    params.calibration.min_separation = settings.min_position_separation_rad;
  if (positions_needed >= 3) params.calibration.positions_needed = positions_needed;
  // A calibration only proposes an axis: the operator accepts or discards it, and until then the device keeps
  // measuring with the axis and zero it has.
  params.calibration.hold_for_acceptance = true;
  return params;
}

// The stored axis (and hinge centre) as the engine takes it.
inline core::AxisEstimate<float> axisFromSettings(const Settings& settings) {
  core::AxisEstimate<float> axis;
  axis.v = core::Vector3<float>(settings.axis[0], settings.axis[1], settings.axis[2]);
  axis.centre = core::Vector3<float>(settings.centre[0], settings.centre[1], settings.centre[2]);
  axis.centre_estimated = axis.centre.squaredNorm() > 0;
  return axis;
}

// Engine time, s since the application's time origin. The application moves the origin forward in whole
// seconds (AngleEngine::rebaseTime) so the value stays below 2 s: float resolution 0.12 µs, i.e. 1 ms steps
// exact to 0.01 %, however long the device runs (device time stays uint64 µs outside the engine).
inline constexpr uint64_t kEngineTimeRebaseUs = 1000000;
inline float engineTime(uint64_t microseconds_since_origin) {
  return static_cast<float>(static_cast<double>(microseconds_since_origin) * 1e-6);
}

}  // namespace rams::app
