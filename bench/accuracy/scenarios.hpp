#pragma once
// The scenarios of issue 2 §4 and their improved-mode targets (median over seeds).
#include <string>
#include <vector>

#include "rams/sim/simulator.hpp"

namespace rams::bench {

struct Targets {
  double static_rmse_deg;
  double static_max_deg;
  double dynamic_rmse_deg;
};

struct Scenario {
  std::string name;         // short, for tables and file names
  std::string description;  // what it simulates
  sim::Mounting mounting;
  sim::SensorErrorModel errors;
  sim::MotionProfile profile;
  Targets targets;
  bool paper_setting = false;  // the paper's own simulation setting (§5, Fig. 11): paper mode's claims apply
};

// quick: shorter sweeps (-60..60°) for the CI smoke version; the full version sweeps -180..180°.
inline std::vector<Scenario> scenarios(bool quick) {
  using sim::degree;
  const auto section7 = [quick](double rate) {
    if (!quick) return sim::MotionProfile::section7(rate);
    sim::MotionProfile profile;
    profile.addCalibration(1.0, rate);
    profile.add({0, 1.0, rate, false});
    profile.addSweep(-60 * degree, 60 * degree, 10 * degree, 1.0, rate);
    return profile;
  };
  const auto section5 = [quick]() {
    if (!quick) return sim::MotionProfile::section5();
    sim::MotionProfile profile;
    profile.addCalibration(1.0, 30 * degree);
    profile.add({0, 1.0, 30 * degree, false});
    profile.addSweep(-60 * degree, 60 * degree, 5 * degree, 1.0, 30 * degree);
    return profile;
  };
  std::vector<Scenario> list;
  for (int test = 1; test <= 3; ++test) {
    list.push_back({"s7-adxl355-v" + std::to_string(test),
                    "§7 protocol, ADXL355/BMI088 noise, Table 4 axis v" + std::to_string(test),
                    sim::Mounting::table4(test), sim::SensorErrorModel::adxl355Bmi088(), section7(30 * degree),
                    {0.010, 0.030, 0.08}});
  }
  list.push_back({"table3-calibrated", "§5 sweep, Table 3 sensors, accelerometer bias removed, Fig. 11 axis",
                  sim::Mounting{}, sim::SensorErrorModel::table3Calibrated(), section5(), {0.010, 0.040, 0.20}, true});
  list.push_back({"table3-bias", "§5 sweep, Table 3 sensors with the 50 mg accelerometer bias left in",
                  sim::Mounting{}, sim::SensorErrorModel::table3(), section5(), {0.050, 0.15, 0.50}});
  sim::Mounting steep;
  steep.axis_elevation = 45 * degree;
  list.push_back({"elevation-45", "§7 protocol, ADXL355/BMI088, hinge axis 45° above the horizontal", steep,
                  sim::SensorErrorModel::adxl355Bmi088(), section7(30 * degree), {0.040, 0.10, 0.20}});
  sim::Mounting lever;
  lever.lever_arm = {0.0, 0.0, 0.5};
  Scenario fast{"fast-lever-flutter", "§7 protocol at 150°/s, 0.5 m lever arm, 0.5 m/s² flutter at 35 Hz while moving",
                lever, sim::SensorErrorModel::adxl355Bmi088(), section7(150 * degree), {0.015, 0.05, 0.10}};
  fast.profile.flutter.amplitude = 0.5;
  fast.profile.flutter.frequency = 35;
  list.push_back(fast);
  return list;
}

}  // namespace rams::bench
