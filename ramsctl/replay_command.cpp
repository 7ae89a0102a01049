// `ramsctl replay`: angles from a recorded raw IMU file.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "atomic_output.hpp"
#include "command.hpp"
#include "csv_format.hpp"
#include "imu_csv.hpp"
#include "options.hpp"
#include "replay.hpp"
#include "rams/proto/device_messages.hpp"

namespace rams::ramsctl {
namespace {

constexpr const char* replay_help = R"(usage: ramsctl replay --input raw.csv --output angles.csv [--mode improved|paper|cao]
                      [--axis VX,VY,VZ] [--zero-at SECONDS] [--smooth] [--accel-bias-walk-ug UG]

Estimates the rotation angle of a hinged surface from a recorded IMU file.

input:   CSV with header t,ax,ay,az,gx,gy,gz (any column order, extra columns ignored): time in s (strictly
         increasing; jitter and gaps are fine), specific force in m/s², angular rate in rad/s, IMU frame B.
         Rough logs are taken as they are: irregular steps, rates from 50 Hz to 2 kHz, held rows (the same IMU
         values repeated for 2-4 rows: interpolated), gaps up to 100 ms (filled in; longer ones are gaps).
output:  CSV t,angle_deg,stationary,angle_unwrapped_deg,sigma_deg,bias_along_axis_deg_s,status with one row per
         input row. angle_deg is wrapped to (-180, 180], zero at the first stationary position in the file,
         positive right-handed about the axis v. An axis estimated from the file is signed so that the
         file's first move between stops is positive (paper mode: v_x >= 0, as §2.1); --axis keeps the
         sign given. status holds the engine's AngleStatus bits.
         The file is written whole or not at all.

options:
  --input PATH      raw IMU CSV
  --output PATH     angle CSV to write
  --mode M          improved (default), paper (Wang et al. 2022 as written) or cao (accelerometer only, ref. [16])
  --axis VX,VY,VZ   hinge axis in B if known (normalised; its sign is kept: positive is right-handed about
                    it; paper mode flips it to v_x >= 0). Without it the axis is first
                    estimated from every stationary position in the file, then the file is processed. With
                    no usable stops it is the gyroscope's principal direction (the file must turn about one
                    axis), and the angle's zero is the first sample.
  --zero-at SECONDS angle zero at the first row at or after this time (s, the file's own clock) instead
  --smooth          offline smoothing: every angle also uses the samples after it (a Rauch-Tung-Striebel pass
                    back over the live filter, the stops as anchors). Better while moving (about half the
                    dynamic error on sweeps, chirps, swings); what the device would have shown live is without it.
  --accel-bias-walk-ug UG
                    the accelerometer's bias random walk in µg/√s, from its datasheet (default %DEFAULT%, the
                    ADXL355's settled floor; 0..100000). Improved mode: sigma_deg counts the drift it gives since
                    the zero was read (walk² (t - t₀) / r²); no angle changes, only sigma_deg.
  --help            this text

A JSON summary (axis, its quality figures, positions used, warnings) goes to stderr.
Exit status: 0 done, 2 bad usage or bad input (nothing written), 1 output could not be written.
)";

constexpr OptionSpec replay_options[] = {
    {"input", true}, {"output", true}, {"mode", true}, {"axis", true}, {"zero-at", true}, {"smooth", false},
    {"accel-bias-walk-ug", true}, {"help", false}};

// µg/√s <-> m/s²/√s: the option's unit at the edge, SensorParams::accel_bias_walk's inside.
constexpr double micro_g = 1e-6 * core::standard_gravity<double>;
constexpr double max_accel_bias_walk_ug = 1e5;  // 0.1 g/√s: beyond any accelerometer, so a unit mix-up

int fail(const std::string& message) {
  std::fprintf(stderr, "ramsctl replay: %s\n", message.c_str());
  return exit_bad_input;
}

std::string numberText(double value) {
  std::string text;
  appendNumber(text, value, 6);
  return text;
}

double degreesOf(double radians) { return radians * 180.0 / 3.14159265358979323846; }

}  // namespace

int runReplay(std::span<const std::string_view> arguments) {
  const auto started = std::chrono::steady_clock::now();
  const Options options(arguments, replay_options);
  if (!options.ok()) return fail(options.error() + " (see ramsctl replay --help)");
  if (options.has("help")) {
    std::string help(replay_help);
    const core::SensorParams<double> defaults;
    help.replace(help.find("%DEFAULT%"), 9, numberText(defaults.accel_bias_walk / micro_g));
    std::fputs(help.c_str(), stdout);
    return exit_ok;
  }
  const auto input = options.value("input");
  const auto output_path = options.value("output");
  if (!input || input->empty()) return fail("--input is required (see ramsctl replay --help)");
  if (!output_path || output_path->empty()) return fail("--output is required (see ramsctl replay --help)");

  core::AngleEngineParams<double> params;
  const std::string mode(options.value("mode").value_or("improved"));
  if (mode == "improved") params.mode = core::EstimatorMode::improved;
  else if (mode == "paper") params.mode = core::EstimatorMode::paper;
  else if (mode == "cao") params.mode = core::EstimatorMode::cao;
  else return fail("unknown --mode '" + mode + "' (improved, paper or cao)");

  std::optional<Eigen::Vector3d> given_axis;
  if (const auto text = options.value("axis")) {
    given_axis = parseVector3(*text);
    if (!given_axis || given_axis->norm() < 1e-9) return fail("--axis needs three numbers vx,vy,vz, not all zero");
  }

  std::optional<double> zero_at;
  if (const auto text = options.value("zero-at")) {
    char* end = nullptr;
    const std::string value(*text);
    const double seconds = std::strtod(value.c_str(), &end);
    if (value.empty() || *end != '\0' || !std::isfinite(seconds)) return fail("--zero-at needs a time in seconds");
    zero_at = seconds;
  }

  const bool walk_given = options.value("accel-bias-walk-ug").has_value();
  if (const auto text = options.value("accel-bias-walk-ug")) {
    const auto value = parseNumber(*text);
    if (!value || *value < 0 || *value > max_accel_bias_walk_ug)
      return fail("--accel-bias-walk-ug '" + std::string(*text) +
                  "': needs the accelerometer bias random walk in µg/√s, a number 0.." +
                  numberText(max_accel_bias_walk_ug));
    params.sensor.accel_bias_walk = *value * micro_g;
  }

  auto read = readImuCsvFile(std::string(*input));
  if (!read) return fail(read.error());
  std::vector<Sample> samples = std::move(*read);
  params.sensor.sample_rate = estimateSampleRate(samples);

  nlohmann::json summary;
  summary["input"] = std::string(*input);
  summary["samples"] = samples.size();
  summary["duration_s"] = samples.back().t - samples.front().t;
  summary["sample_rate_hz"] = params.sensor.sample_rate;
  summary["mode"] = mode;
  summary["accel_bias_walk"] = {{"ug_sqrt_s", params.sensor.accel_bias_walk / micro_g},
                                {"source", walk_given ? "--accel-bias-walk-ug" : "default (ADXL355 floor)"}};
  nlohmann::json warnings = nlohmann::json::array();

  core::AxisEstimate<double> axis;
  bool start_at_first_sample = false;
  if (given_axis) {
    axis = axisFromVector(*given_axis);
    summary["axis"] = {{"source", "--axis"}, {"v", {axis.v.x(), axis.v.y(), axis.v.z()}}};
    if (mode == "paper" && core::canonicalAxis<double>(axis.v).dot(axis.v) < 0)
      warnings.push_back("paper mode flips --axis to its sign convention v_x >= 0: angles are negated");
  } else {
    const auto calibration = calibrateOffline(samples, params);
    if (calibration.accepted) {
      axis = calibration.axis;
      summary["axis"] = {{"source", "estimated from the file"},
                         {"v", {axis.v.x(), axis.v.y(), axis.v.z()}},
                         {"positions_used", axis.positions_used},
                         {"plane_residual_m_s2", axis.plane_residual},
                         {"spread_deg", degreesOf(axis.spread)},
                         {"elevation_deg", degreesOf(axis.elevation)},
                         {"axis_sigma_deg", degreesOf(axis.axis_sigma)},
                         {"gyro_axis_angle_deg", axis.gyro_axis_angle < 0 ? nlohmann::json(nullptr)
                                                                           : nlohmann::json(degreesOf(axis.gyro_axis_angle))},
                         {"centre_estimated", axis.centre_estimated},
                         {"centre_m_s2", {axis.centre.x(), axis.centre.y(), axis.centre.z()}},
                         {"from_gyro", axis.from_gyro}};
      for (int i = 0; i < proto::calibration_warnings::kCount; ++i) {
        const auto bit = static_cast<std::uint16_t>(1u << i);
        if (calibration.warnings & bit) warnings.push_back(proto::describeCalibrationWarning(bit));
      }
    } else {
      // No usable stops: the gyroscope's principal direction, the zero at the first sample.
      const GyroAxis gyro = axisFromGyro(samples, params);
      if (!gyro.accepted)
        return fail(std::string(*input) + ": cannot estimate the hinge axis from the file: no usable stops (" +
                    core::describe(calibration.reason) + ") and " + gyro.why +
                    " (or give the axis with --axis vx,vy,vz)");
      axis = gyro.axis;
      start_at_first_sample = true;
      summary["axis"] = {{"source", "gyroscope principal direction (no usable stops)"},
                         {"v", {axis.v.x(), axis.v.y(), axis.v.z()}},
                         {"rotation_deg", gyro.rotation_deg},
                         {"off_axis_share", gyro.off_axis_share},
                         {"from_gyro", true}};
      warnings.push_back("no usable stops (" + std::string(core::describe(calibration.reason)) +
                         "): the axis is the gyroscope's principal direction, signed so that the first move is "
                         "positive; the angle is integrated from the gyroscope and drifts with its bias (sigma_deg "
                         "says how far)");
      if (!zero_at)
        warnings.push_back("angle zero at the first sample (t = " + std::to_string(samples.front().t) +
                           " s): there is no stop to take it at (--zero-at SECONDS chooses another time)");
    }
  }

  // The outputs are kept so that --zero-at can move the zero to a later row.
  std::vector<core::AngleOutput<double>> outputs;
  outputs.reserve(samples.size());
  const auto keep = [&](const Sample&, const core::AngleOutput<double>& out) { outputs.push_back(out); };
  if (options.has("smooth"))
    smoothWithAxis(samples, params, axis, keep, start_at_first_sample);
  else
    runWithAxis(samples, params, axis, keep, start_at_first_sample);
  if (options.has("smooth")) warnings.push_back("angles smoothed offline (--smooth): each uses the samples after it");
  if (zero_at) {
    std::size_t row = 0;
    while (row < samples.size() && samples[row].t < *zero_at) ++row;
    if (row == samples.size())
      return fail("--zero-at " + std::to_string(*zero_at) + " s is after the file's last row (t = " +
                  std::to_string(samples.back().t) + " s)");
    if (outputs[row].sigma >= core::pi<double> || !(outputs[row].status & core::zero_set))
      return fail("--zero-at " + std::to_string(*zero_at) + " s: the engine has no angle there yet (no axis or "
                  "waiting for a stop); choose a later time");
    const double offset = outputs[row].theta_unwrapped;
    for (auto& out : outputs) {
      out.theta_unwrapped -= offset;
      out.theta = core::wrapAngle(out.theta - offset);
    }
    warnings.push_back("angle zero at t = " + std::to_string(samples[row].t) + " s (--zero-at)");
  }

  AtomicOutputFile output{std::string(*output_path)};
  if (!output.isOpen()) {
    std::fprintf(stderr, "ramsctl replay: cannot create %s\n", output.path().c_str());
    return exit_failure;
  }
  std::string text = "t,angle_deg,stationary,angle_unwrapped_deg,sigma_deg,bias_along_axis_deg_s,status\n";
  std::size_t stationary = 0, gaps = 0, rejected = 0, saturated = 0, refused_accel = 0, refused_rate = 0,
              rolled_back = 0;
  bool zero_set = false;
  for (std::size_t row = 0; row < samples.size(); ++row) {
    const Sample& sample = samples[row];
    const core::AngleOutput<double>& out = outputs[row];
    appendNumber(text, sample.t, 12);
    text.push_back(',');
    appendNumber(text, degreesOf(out.theta), 9);
    text += out.stationary ? ",1," : ",0,";
    appendNumber(text, degreesOf(out.theta_unwrapped), 9);
    text.push_back(',');
    appendNumber(text, degreesOf(out.sigma), 4);
    text.push_back(',');
    appendNumber(text, degreesOf(out.bias_along_axis), 5);
    text.push_back(',');
    appendInteger(text, out.status);
    text.push_back('\n');
    if (text.size() > (1 << 16)) {
      output.write(text);
      text.clear();
    }
    stationary += out.stationary;
    gaps += (out.status & core::gap) != 0;
    rejected += (out.status & core::input_rejected) != 0;
    saturated += (out.status & core::saturated) != 0;
    refused_accel += (out.status & core::accel_refused) != 0;
    refused_rate += (out.status & core::zero_rate_refused) != 0;
    rolled_back += (out.status & core::onset_rolled_back) != 0;
    zero_set = zero_set || (out.status & core::zero_set) != 0;
  }
  output.write(text);
  if (!output.commit()) {
    std::fprintf(stderr, "ramsctl replay: writing %s failed (nothing written)\n", output.path().c_str());
    return exit_failure;
  }
  if (!zero_set) warnings.push_back("the surface was never stationary with a valid axis: no angle zero, angles are 0");
  if (gaps > 0) warnings.push_back(std::to_string(gaps) + " time steps longer than the engine's max_time_step (gaps)");
  if (saturated > 0) warnings.push_back(std::to_string(saturated) + " samples with a saturated sensor channel");
  const Repaired repaired = repairRecording(samples, params);
  if (repaired.held_rows > 0)
    warnings.push_back(std::to_string(repaired.held_rows) +
                       " held rows (IMU values repeated from the row before) were interpolated");
  if (repaired.filled_gaps > 0)
    warnings.push_back(std::to_string(repaired.filled_gaps) + " gaps of up to " +
                       std::to_string(static_cast<int>(max_filled_gap * 1000)) + " ms were filled in (" +
                       std::to_string(repaired.filled_rows) + " rows interpolated; the row after each has status gap)");
  if (refused_accel > 0 || refused_rate > 0 || rolled_back > 0)
    warnings.push_back("updates refused: " + std::to_string(refused_accel) + " accelerometer, " +
                       std::to_string(refused_rate) + " zero-rate; " + std::to_string(rolled_back) +
                       " rollbacks at stop ends or slow onsets (status bits accel_refused, zero_rate_refused, "
                       "onset_rolled_back)");
  summary["output"] = output.path();
  summary["stationary_samples"] = stationary;
  summary["rejected_samples"] = rejected;
  summary["warnings"] = warnings;
  summary["elapsed_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::fprintf(stderr, "%s\n", summary.dump().c_str());
  return exit_ok;
}

}  // namespace rams::ramsctl
