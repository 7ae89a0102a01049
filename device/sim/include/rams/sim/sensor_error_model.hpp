#pragma once
// Error models of the accelerometer and gyroscope triads, with presets for the paper's Table 3 and for the
// ADXL355 + BMI088 pair of its section 4. SI units throughout (m/s², rad/s, s).
#include <string_view>

namespace rams::sim {

inline constexpr double standard_gravity = 9.80665;       // m/s²
inline constexpr double degree = 3.14159265358979323846 / 180.0;  // rad per degree
inline constexpr double milli_g = 1e-3 * standard_gravity;      // m/s² per mg
inline constexpr double micro_g = 1e-6 * standard_gravity;      // m/s² per µg

// One sensor triad (three identical axes). Unit U is m/s² for the accelerometer and rad/s for the gyroscope.
struct TriadErrorModel {
  double bias = 0;              // U, constant bias magnitude per axis; each axis gets +bias or -bias from the seed
  double noise_density = 0;     // U/√Hz, one-sided white-noise density as in datasheets; per-sample standard
                                //   deviation is noise_density * sqrt(sample_rate / 2) (white over the Nyquist band)
  double bias_random_walk = 0;  // U/√s (= U·√Hz), bias random walk: the bias moves by this * sqrt(dt) per step
  double scale_error = 0;       // fraction, scale-factor error magnitude per axis; sign per axis from the seed
  double resolution = 0;        // U, quantisation step (one LSB); 0 = no quantisation
  double range = 0;             // U, full scale: readings saturate at ±range; 0 = unlimited
};

struct SensorErrorModel {
  TriadErrorModel accel;  // m/s²
  TriadErrorModel gyro;   // rad/s

  // Table 3 of the paper: accelerometer bias 50 mg, noise 50 µg/√Hz, random walk 10 µg·√Hz;
  // gyroscope bias 0.7 °/s, noise 0.02 °/s/√Hz, random walk 0.014 °/s·√Hz. No quantisation or saturation.
  static SensorErrorModel table3() {
    SensorErrorModel model;
    model.accel.bias = 50 * milli_g;
    model.accel.noise_density = 50 * micro_g;
    model.accel.bias_random_walk = 10 * micro_g;
    model.gyro.bias = 0.7 * degree;
    model.gyro.noise_density = 0.02 * degree;
    model.gyro.bias_random_walk = 0.014 * degree;
    return model;
  }

  // Table 3 with the accelerometer bias removed (the accelerometer calibrated as in the paper's ref. [30]).
  static SensorErrorModel table3Calibrated() {
    SensorErrorModel model = table3();
    model.accel.bias = 0;
    return model;
  }

  // ADXL355 (±8 g range, 20-bit: 15.6 µg/LSB, 22.5 µg/√Hz) and BMI088 gyroscope (±1000 °/s, 16-bit,
  // 0.014 °/s/√Hz), both calibrated: the residual biases (0.2 mg, 0.1 °/s) and the random walks
  // (1 µg·√Hz, 0.003 °/s·√Hz) are assumptions, not datasheet figures.
  static SensorErrorModel adxl355Bmi088() {
    SensorErrorModel model;
    model.accel.bias = 0.2 * milli_g;
    model.accel.noise_density = 22.5 * micro_g;
    model.accel.bias_random_walk = 1 * micro_g;
    model.accel.resolution = 15.6 * micro_g;
    model.accel.range = 8 * standard_gravity;
    model.gyro.bias = 0.1 * degree;
    model.gyro.noise_density = 0.014 * degree;
    model.gyro.bias_random_walk = 0.003 * degree;
    model.gyro.resolution = 1000.0 / 32768.0 * degree;
    model.gyro.range = 1000 * degree;
    return model;
  }

  // No errors at all: the readings are the physics.
  static SensorErrorModel ideal() { return {}; }

  // A preset by the name tools use: "adxl355-bmi088", "table3", "table3-calibrated", "ideal".
  static bool byName(std::string_view name, SensorErrorModel& model) {
    if (name == "adxl355-bmi088") model = adxl355Bmi088();
    else if (name == "table3") model = table3();
    else if (name == "table3-calibrated") model = table3Calibrated();
    else if (name == "ideal") model = ideal();
    else return false;
    return true;
  }
};

}  // namespace rams::sim
