// Everything the device keeps across a power cycle. Plain, fixed layout (only 4-byte fields), so the
// same bytes mean the same on the target and on the host simulated device.
#pragma once
#include <array>
#include <cstdint>

namespace rams::app {

// Per-sensor calibration as in ref. [30]: corrected = misalignment_scale · (reading − bias), then the
// chip axes are mapped into frame B: in_b = mounting · corrected.
struct SensorCalibration {
  std::array<float, 3> bias{};  // chip units after conversion (m/s² or rad/s), default 0
  std::array<float, 9> misalignment_scale{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major 3×3, dimensionless, default I
  std::array<float, 9> mounting{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major 3×3 rotation chip -> B, default I
};

// Layout versions only append fields: a record of an older version is the prefix of this struct, and
// SettingsStore::load() reads it with the appended fields at their defaults.
struct Settings {
  static constexpr uint32_t kLayoutVersion = 2;
  uint32_t layout_version = kLayoutVersion;
  uint32_t axis_valid = 0;                     // 1 when `axis` holds a calibrated or commanded axis
  std::array<float, 3> axis{1, 0, 0};          // unit hinge axis v in B
  std::array<float, 3> centre{};               // m/s², centre of the gravity circle in B (0 = paper model)
  uint32_t zero_valid = 0;                     // 1 when `zero_reference` is set (tare done)
  std::array<float, 3> zero_reference{};       // m/s², mean accelerometer reading ā0 at θ = 0, in B
  float output_rate_hz = 100;                  // Hz, measurement output rate (decimated from 1 kHz), default 100
  uint32_t raw_streaming = 0;                  // 1 = raw_imu frames at the full sample rate, default off
  float stationary_rate_threshold_radps = 0;   // rad/s, ZVD threshold on windowed |ω − bias|; 0 = engine default
  float stationary_accel_variance_m2ps4 = 0;   // m²/s⁴, ZVD threshold on the windowed accel covariance trace;
                                               //   0 = engine default
  float min_position_separation_rad = 0;       // rad, calibration position separation; 0 = engine default
  SensorCalibration accel;                     // ADXL355
  SensorCalibration gyro;                      // BMI088 gyroscope
  // version 2
  uint32_t invert = 0;                         // 1 = the operator flipped the positive direction: θ = −θ(axis)
  uint32_t zero_source = 0;                    // proto::ZeroSource of zero_reference
};
// Bytes of a version 1 record (everything before `invert`).
inline constexpr uint32_t kSettingsVersion1Size = 236;
static_assert(sizeof(Settings) == kSettingsVersion1Size + 2 * sizeof(uint32_t), "version 2 appends two fields");

}  // namespace rams::app
