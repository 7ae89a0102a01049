// `ramsctl simulate`: writes a simulated raw IMU file (with the true angle) so that replay can be tried
// without hardware.
#include <cstdio>
#include <nlohmann/json.hpp>
#include <string>

#include "atomic_output.hpp"
#include "command.hpp"
#include "csv_format.hpp"
#include "options.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::ramsctl {
namespace {

constexpr const char* simulate_help = R"(usage: ramsctl simulate --output raw.csv [options]

Writes a simulated IMU recording of a hinged surface: CSV with header
t,ax,ay,az,gx,gy,gz,theta_true_deg,stationary_true (s, m/s², rad/s in the IMU frame B; the true angle in
degrees about the axis with the paper's sign convention, 0 at the start). Feed it to `ramsctl replay`.

options:
  --output PATH        file to write (written whole or not at all)
  --profile NAME       section7 (default: 3 calibration rotations, then -180..180° pausing 1 s every 10°)
                       or section5 (-180..180° in 5° steps, 1 s each)
  --sensors NAME       adxl355-bmi088 (default), table3, table3-calibrated, ideal
  --axis VX,VY,VZ      hinge axis in B (default 0.1734,0.9835,-0.0523, the paper's Fig. 11 axis)
  --elevation DEG      hinge axis elevation above the horizontal (default 0)
  --lever-arm X,Y,Z    IMU position from the hinge axis in B, m (default 0,0,0)
  --rate-deg-s R       peak rate of the moves, °/s (default 30)
  --sample-rate HZ     sample rate (default 1000)
  --seed N             random seed (default 1)
  --help               this text
)";

constexpr OptionSpec simulate_options[] = {
    {"output", true}, {"profile", true},  {"sensors", true},     {"axis", true},  {"elevation", true},
    {"lever-arm", true}, {"rate-deg-s", true}, {"sample-rate", true}, {"seed", true}, {"help", false}};

int usageError(const std::string& message) {
  std::fprintf(stderr, "ramsctl simulate: %s (see ramsctl simulate --help)\n", message.c_str());
  return exit_bad_input;
}

}  // namespace

int runSimulate(std::span<const std::string_view> arguments) {
  const Options options(arguments, simulate_options);
  if (!options.ok()) return usageError(options.error());
  if (options.has("help")) {
    std::fputs(simulate_help, stdout);
    return exit_ok;
  }
  const auto output_path = options.value("output");
  if (!output_path || output_path->empty()) return usageError("--output is required");

  double rate = 30 * sim::degree;
  if (const auto text = options.value("rate-deg-s")) {
    const auto value = parseNumber(*text);
    if (!value || *value <= 0) return usageError("--rate-deg-s needs a positive number of °/s");
    rate = *value * sim::degree;
  }
  const std::string profile_name(options.value("profile").value_or("section7"));
  sim::MotionProfile profile;
  if (profile_name == "section7") profile = sim::MotionProfile::section7(rate);
  else if (profile_name == "section5") profile = sim::MotionProfile::section5(rate);
  else return usageError("unknown --profile '" + profile_name + "' (section7 or section5)");

  sim::SensorErrorModel errors;
  const std::string sensors(options.value("sensors").value_or("adxl355-bmi088"));
  if (!sim::SensorErrorModel::byName(sensors, errors)) return usageError("unknown --sensors '" + sensors + "'");

  sim::Mounting mounting;
  if (const auto text = options.value("axis")) {
    const auto axis = parseVector3(*text);
    if (!axis || axis->norm() < 1e-6) return usageError("--axis needs three numbers vx,vy,vz, not all zero");
    mounting.axis_in_body = *axis;
  }
  if (const auto text = options.value("elevation")) {
    const auto value = parseNumber(*text);
    if (!value || std::abs(*value) > 90) return usageError("--elevation needs degrees in -90..90");
    mounting.axis_elevation = *value * sim::degree;
  }
  if (const auto text = options.value("lever-arm")) {
    const auto value = parseVector3(*text);
    if (!value) return usageError("--lever-arm needs three numbers x,y,z in metres");
    mounting.lever_arm = *value;
  }
  double sample_rate = 1000;
  if (const auto text = options.value("sample-rate")) {
    const auto value = parseNumber(*text);
    if (!value || *value < 10 || *value > 100000) return usageError("--sample-rate needs 10..100000 Hz");
    sample_rate = *value;
  }
  uint64_t seed = 1;
  if (const auto text = options.value("seed")) {
    const auto value = parseNumber(*text);
    if (!value || *value < 0 || *value != std::floor(*value)) return usageError("--seed needs a whole number >= 0");
    seed = static_cast<uint64_t>(*value);
  }

  AtomicOutputFile output{std::string(*output_path)};
  if (!output.isOpen()) {
    std::fprintf(stderr, "ramsctl simulate: cannot create %s\n", output.path().c_str());
    return exit_failure;
  }
  sim::ImuSimulator<double> simulator(mounting, errors, profile, seed, sample_rate);
  std::string text = "t,ax,ay,az,gx,gy,gz,theta_true_deg,stationary_true\n";
  sim::SimSample<double> sample;
  std::size_t count = 0;
  while (simulator.next(sample)) {
    appendImuFields(text, sample.imu);
    text.push_back(',');
    appendNumber(text, sample.theta_true / sim::degree);
    text += sample.stationary_true ? ",1\n" : ",0\n";
    ++count;
    if (text.size() > (1 << 16)) {
      output.write(text);
      text.clear();
    }
  }
  output.write(text);
  if (!output.commit()) {
    std::fprintf(stderr, "ramsctl simulate: writing %s failed\n", output.path().c_str());
    return exit_failure;
  }
  const Eigen::Vector3d axis = simulator.axisTrue();
  const nlohmann::json summary = {{"output", output.path()},
                                  {"samples", count},
                                  {"duration_s", static_cast<double>(count) / sample_rate},
                                  {"axis_true", {axis.x(), axis.y(), axis.z()}},
                                  {"sensors", sensors},
                                  {"profile", profile_name},
                                  {"seed", seed}};
  std::fprintf(stderr, "%s\n", summary.dump().c_str());
  return exit_ok;
}

}  // namespace rams::ramsctl
