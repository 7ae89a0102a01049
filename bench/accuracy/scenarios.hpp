#pragma once
// The accuracy scenarios (the paper's §5 and §7 protocols, other mountings, continuous motion) and their
// improved-mode targets (median over seeds).
#include <string>
#include <vector>

#include "rams/sim/simulator.hpp"

namespace rams::bench {

struct Targets {
  double static_rmse_deg;
  double static_max_deg;
  double dynamic_rmse_deg;
  double smooth_dynamic_rmse_deg = 0;  // replay --smooth, where the issue sets one (0: none)
};

struct Scenario {
  std::string name;         // short, for tables and file names
  std::string description;  // what it simulates
  sim::Mounting mounting;
  sim::SensorErrorModel errors;
  sim::MotionProfile profile;
  Targets targets;
  bool paper_setting = false;  // the paper's own simulation setting (§5, Fig. 11): paper mode's claims apply
  bool rough = false;          // re-sampled as a rough logger writes it (evaluation.hpp: roughen)
  // The improved-mode targets are checked by --check-factor only where the engine is meant to meet them today;
  // the continuous-motion targets are listed (and reported) before the engine meets them.
  bool checked = true;
};

// The rough-logger variant of a scenario: same motion and sensors, rows as a cheap logger writes them.
inline Scenario roughVariant(Scenario scenario) {
  scenario.name += "-rough";
  scenario.description += "; rough logger: 100-170 Hz, ±1 ms step jitter, held rows, one 64 ms gap";
  scenario.rough = true;
  scenario.targets.dynamic_rmse_deg *= 2;  // within 2x of the clean figures
  scenario.targets.smooth_dynamic_rmse_deg *= 2;
  return scenario;
}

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

  // Continuous motion: moves with a slow onset, oscillation with no rest, a free swing. Each also as a rough
  // logger writes it. Targets: live figures of the continuous-motion goals (static as every other scenario).
  sim::Mounting onset_mounting = sim::Mounting::table4(1);
  onset_mounting.lever_arm = {0.0, 0.0, 0.15};
  Scenario onset{"onset-sweep", "§7 protocol at 40°/s peak (min-jerk: slow onset), 0.15 m lever arm, ADXL355/BMI088",
                 onset_mounting, sim::SensorErrorModel::adxl355Bmi088(), section7(40 * degree), {0.012, 0.04, 0.03, 0.015}};
  sim::Mounting chirp_mounting = sim::Mounting::table4(1);
  chirp_mounting.lever_arm = {0.0, 0.0, 0.3};
  Scenario chirp{"chirp", "calibration, 1 s at 0°, then a ±15° chirp 0.2 → 3 Hz with no rest, 0.3 m lever arm, "
                          "0.2 m/s² flutter at 35 Hz",
                 chirp_mounting, sim::SensorErrorModel::adxl355Bmi088(), {}, {0.012, 0.04, 0.10, 0.04}};
  chirp.profile.addCalibration(1.0, 30 * degree);
  chirp.profile.add({0, 1.0, 30 * degree, false});
  chirp.profile.tail = {sim::TailKind::chirp, quick ? 20.0 : 60.0, 15 * degree, 0.2, 3.0, 1.0, 0};
  chirp.profile.flutter.amplitude = 0.2;
  chirp.profile.flutter.frequency = 35;
  sim::Mounting swing_mounting = sim::Mounting::table4(2);
  swing_mounting.lever_arm = {0.0, 0.0, 0.5};
  Scenario swing{"free-swing", "calibration, 1 s at 0° and at 60°, then released: a 0.5 Hz swing decaying "
                               "(τ = 30 s) with no rest, 0.5 m lever arm",
                 swing_mounting, sim::SensorErrorModel::adxl355Bmi088(), {}, {0.012, 0.04, 0.30, 0.15}};
  swing.profile.addCalibration(1.0, 30 * degree);
  swing.profile.add({0, 1.0, 30 * degree, false});
  swing.profile.add({60 * degree, 1.0, 30 * degree, false});
  swing.profile.tail = {sim::TailKind::swing, quick ? 20.0 : 60.0, 0, 0.5, 0, 0, 30.0};
  for (const Scenario* continuous : {&onset, &chirp, &swing}) list.push_back(*continuous);
  for (const Scenario* continuous : {&onset, &chirp, &swing}) list.push_back(roughVariant(*continuous));
  return list;
}

}  // namespace rams::bench
