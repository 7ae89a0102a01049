#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

namespace rams::bench {
namespace {

constexpr double coverage_target = 0.95;  // share within 2σ
constexpr double nees_low = 0.5, nees_high = 2.0;
constexpr double axis_error_target_deg = 0.05;   // three 1 s calibration stops, ADXL355 noise
constexpr double paper_static_max_deg = 0.05;    // Fig. 11 / Fig. 14
constexpr double paper_static_rmse_deg = 0.02;   // Table 5

template <class Metric>
Statistic over(const ModeRuns& runs, Metric metric, bool lowest_is_worst = false) {
  std::vector<double> values;
  bool rejected = false;
  for (const auto& run : runs.runs) {
    if (run.calibrated) values.push_back(metric(run));
    else rejected = true;
  }
  Statistic statistic;
  if (values.empty()) {
    statistic.worst = INFINITY;
    return statistic;
  }
  std::sort(values.begin(), values.end());
  const std::size_t n = values.size();
  statistic.median = n % 2 ? values[n / 2] : 0.5 * (values[n / 2 - 1] + values[n / 2]);
  statistic.lowest = values.front();
  statistic.highest = values.back();
  statistic.worst = rejected ? INFINITY : lowest_is_worst ? values.front() : values.back();
  return statistic;
}

std::string number(double value) {
  if (std::isnan(value)) return "n/a";
  if (std::isinf(value)) return "rejected";
  char text[32];
  std::snprintf(text, sizeof text, value < 0.1 ? "%.4f" : (value < 10 ? "%.3f" : "%.1f"), value);
  return text;
}

std::string pair(const Statistic& statistic) { return number(statistic.median) + " / " + number(statistic.worst); }

// A ratio near 1 (σ coverage, NEES): three decimals, three significant digits from 10 on.
std::string ratioNumber(double value) {
  if (std::isnan(value)) return "n/a";
  if (std::isinf(value)) return "rejected";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, value < 10 ? "%.3f" : "%.3g", value);
  return buffer;
}

std::string ratio(const Statistic& statistic) {
  return ratioNumber(statistic.median) + " / " + ratioNumber(statistic.worst);
}

// NEES must lie in [0.5, 2] on every seed, so both ends are shown: median / lowest / highest.
std::string spread(const Statistic& statistic) {
  if (std::isinf(statistic.worst)) return "rejected";
  return ratioNumber(statistic.median) + " / " + ratioNumber(statistic.lowest) + " / " +
         ratioNumber(statistic.highest);
}

std::string count(const Statistic& statistic) {
  if (std::isinf(statistic.worst)) return "rejected";
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.0f / %.0f", statistic.median, statistic.worst);
  return buffer;
}

bool hasAxisTarget(const Scenario& scenario) { return scenario.name.rfind("s7-adxl355", 0) == 0; }

}  // namespace

std::string runLabel(const ModeRuns& runs) {
  return std::string(modeName(runs.mode)) + (runs.smooth ? " --smooth" : "");
}

Statistic staticRmse(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.static_rmse_deg; }); }
Statistic staticMax(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.static_max_deg; }); }
Statistic dynamicRmse(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.dynamic_rmse_deg; }); }
Statistic axisError(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.axis_error_deg; }); }
Statistic coverage(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.coverage; }, true); }
Statistic nees(const ModeRuns& runs) { return over(runs, [](const RunResult& r) { return r.nees; }); }
Statistic unmarkedJumps(const ModeRuns& runs) {
  return over(runs, [](const RunResult& r) { return static_cast<double>(r.unmarked_jumps); });
}

std::vector<std::string> checkTargets(const std::vector<ScenarioRuns>& results, double factor) {
  std::vector<std::string> failures;
  const auto check = [&](const std::string& what, double value, double bound) {
    if (!(value <= bound * factor)) {
      char line[256];
      std::snprintf(line, sizeof line, "%s = %s°, bound %.4f° (target %.4f° x %.1f)", what.c_str(),
                    number(value).c_str(), bound * factor, bound, factor);
      failures.emplace_back(line);
    }
  };
  for (const auto& scenario_runs : results) {
    const Scenario& scenario = *scenario_runs.scenario;
    for (const auto& mode_runs : scenario_runs.modes) {
      const std::string prefix = scenario.name + " " + runLabel(mode_runs) + " ";
      if (mode_runs.mode == core::EstimatorMode::improved && scenario.checked) {
        // Honest sigma (coverage ≥ 95 %, NEES in [0.5, 2]), the same factor looser.
        const auto honest = [&](const std::string& what, double value, double low, double high) {
          if (!(value >= low && value <= high)) {
            char line[256];
            std::snprintf(line, sizeof line, "%s = %s, bounds [%.3f, %.3f]", what.c_str(), number(value).c_str(), low,
                          high);
            failures.emplace_back(line);
          }
        };
        honest(prefix + "sigma coverage median", coverage(mode_runs).median, 1 - factor * (1 - coverage_target), 1);
        // Every seed's NEES, not only the median's: the lowest and the highest seed are both checked.
        const Statistic n = nees(mode_runs);
        honest(prefix + "NEES lowest seed", n.lowest, nees_low / factor, nees_high * factor);
        honest(prefix + "NEES highest seed", n.highest, nees_low / factor, nees_high * factor);
      }
      if (mode_runs.mode == core::EstimatorMode::improved && mode_runs.smooth && scenario.checked &&
          scenario.targets.smooth_dynamic_rmse_deg > 0)
        check(prefix + "dynamic RMSE median", dynamicRmse(mode_runs).median, scenario.targets.smooth_dynamic_rmse_deg);
      if (mode_runs.mode == core::EstimatorMode::improved && !mode_runs.smooth && scenario.checked) {
        check(prefix + "static RMSE median", staticRmse(mode_runs).median, scenario.targets.static_rmse_deg);
        check(prefix + "max static error median", staticMax(mode_runs).median, scenario.targets.static_max_deg);
        check(prefix + "dynamic RMSE median", dynamicRmse(mode_runs).median, scenario.targets.dynamic_rmse_deg);
        if (hasAxisTarget(scenario))
          check(prefix + "axis error median", axisError(mode_runs).median, axis_error_target_deg);
      }
      if (mode_runs.mode == core::EstimatorMode::paper && scenario.paper_setting) {
        check(prefix + "max static error median (paper Fig. 11 claim)", staticMax(mode_runs).median,
              paper_static_max_deg);
        check(prefix + "static RMSE median (paper Table 5 claim)", staticRmse(mode_runs).median,
              paper_static_rmse_deg);
      }
    }
  }
  return failures;
}

std::string markdownTable(const std::vector<ScenarioRuns>& results) {
  std::ostringstream out;
  out << "All angles in degrees; each cell is median / worst over seeds. Static: truly stationary samples from "
         "0.2 s after each stop; dynamic: samples while moving; axis error: angle between estimated and true v. "
         "σ coverage: share of measuring samples with |error| ≤ 2σ (median / lowest); NEES: mean error²/σ² "
         "(median / lowest / highest; honest: all in [0.5, 2]); jumps: samples whose angle moved > 5σ more than the truth with no status bit "
         "(median / most). A target in parentheses is not yet checked by --check-factor.\n\n"
      << "| scenario | mode | static RMSE | max static error | dynamic RMSE | axis error | σ coverage | NEES | jumps "
         "| improved-mode target (static RMSE / max / dynamic RMSE) |\n"
      << "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const auto& scenario_runs : results) {
    const Scenario& scenario = *scenario_runs.scenario;
    for (const auto& mode_runs : scenario_runs.modes) {
      out << "| " << scenario.name << " | " << runLabel(mode_runs) << " | " << pair(staticRmse(mode_runs))
          << " | " << pair(staticMax(mode_runs)) << " | " << pair(dynamicRmse(mode_runs)) << " | "
          << pair(axisError(mode_runs)) << " | " << ratio(coverage(mode_runs)) << " | " << spread(nees(mode_runs))
          << " | " << count(unmarkedJumps(mode_runs)) << " | ";
      if (mode_runs.smooth) {
        if (scenario.targets.smooth_dynamic_rmse_deg > 0)
          out << (scenario.checked ? "" : "(") << "dynamic ≤ " << scenario.targets.smooth_dynamic_rmse_deg
              << (scenario.checked ? "" : ")");
      } else if (mode_runs.mode == core::EstimatorMode::improved) {
        out << (scenario.checked ? "" : "(") << "≤ " << scenario.targets.static_rmse_deg << " / ≤ "
            << scenario.targets.static_max_deg << " / ≤ " << scenario.targets.dynamic_rmse_deg
            << (scenario.checked ? "" : ")");
        if (hasAxisTarget(scenario)) out << "; axis ≤ " << axis_error_target_deg;
      } else if (mode_runs.mode == core::EstimatorMode::paper && scenario.paper_setting) {
        out << "paper's claim: static RMSE ≤ " << paper_static_rmse_deg << ", max < " << paper_static_max_deg;
      }
      out << " |\n";
      std::size_t rejected = 0;
      for (const auto& run : mode_runs.runs) rejected += !run.calibrated;
      if (rejected > 0) {
        for (const auto& run : mode_runs.runs) {
          if (run.calibrated) continue;
          out << "|  | ↳ " << rejected << " of " << mode_runs.runs.size() << " calibrations rejected: " << run.rejection
              << " | | | | | | | | |\n";
          break;
        }
      }
    }
  }
  out << "\nScenarios:\n";
  for (const auto& scenario_runs : results)
    out << "- " << scenario_runs.scenario->name << ": " << scenario_runs.scenario->description << "\n";
  return out.str();
}

void writeCsv(const std::vector<ScenarioRuns>& results, const std::string& directory) {
  std::ofstream runs(directory + "/runs.csv");
  runs << "scenario,mode,seed,calibrated,static_rmse_deg,static_max_deg,dynamic_rmse_deg,axis_error_deg,coverage_2sigma,"
          "nees,unmarked_jumps,rejection\n";
  std::ofstream summary(directory + "/summary.csv");
  summary << "scenario,mode,static_rmse_median_deg,static_rmse_worst_deg,static_max_median_deg,static_max_worst_deg,"
             "dynamic_rmse_median_deg,dynamic_rmse_worst_deg,axis_error_median_deg,axis_error_worst_deg,"
             "target_static_rmse_deg,target_static_max_deg,target_dynamic_rmse_deg\n";
  std::ofstream stops(directory + "/stops.csv");
  stops << "scenario,mode,seed,angle_deg,max_static_error_deg\n";
  for (const auto& scenario_runs : results) {
    const Scenario& scenario = *scenario_runs.scenario;
    for (const auto& mode_runs : scenario_runs.modes) {
      const std::string label = runLabel(mode_runs);
      const char* mode = label.c_str();
      for (std::size_t i = 0; i < mode_runs.runs.size(); ++i) {
        const RunResult& run = mode_runs.runs[i];
        runs << scenario.name << ',' << mode << ',' << mode_runs.seeds[i] << ',' << run.calibrated << ','
             << run.static_rmse_deg << ',' << run.static_max_deg << ',' << run.dynamic_rmse_deg << ','
             << run.axis_error_deg << ',' << run.coverage << ',' << run.nees << ',' << run.unmarked_jumps << ",\""
             << run.rejection << "\"\n";
        for (const auto& stop : run.stops)
          stops << scenario.name << ',' << mode << ',' << mode_runs.seeds[i] << ',' << stop.angle_deg << ','
                << stop.max_error_deg << '\n';
      }
      const auto s = staticRmse(mode_runs), m = staticMax(mode_runs), d = dynamicRmse(mode_runs),
                 a = axisError(mode_runs);
      summary << scenario.name << ',' << mode << ',' << s.median << ',' << s.worst << ',' << m.median << ','
              << m.worst << ',' << d.median << ',' << d.worst << ',' << a.median << ',' << a.worst << ','
              << scenario.targets.static_rmse_deg << ',' << scenario.targets.static_max_deg << ','
              << scenario.targets.dynamic_rmse_deg << '\n';
    }
  }
}

// Like the paper's Fig. 11: the largest static error at each stop angle, worst over seeds, one line per mode,
// logarithmic error axis.
void writeSvg(const ScenarioRuns& results, const std::string& path) {
  constexpr double width = 760, height = 420, left = 70, right = 130, top = 40, bottom = 50;
  constexpr double log_low = -4, log_high = 1;  // 1e-4° .. 10°
  const double plot_width = width - left - right, plot_height = height - top - bottom;
  const auto x_of = [&](double angle) { return left + (angle + 180) / 360 * plot_width; };
  const auto y_of = [&](double error) {
    const double lg = std::clamp(std::log10(std::max(error, 1e-12)), log_low, log_high);
    return top + (log_high - lg) / (log_high - log_low) * plot_height;
  };
  const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c"};
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
      << "<text x=\"" << left << "\" y=\"22\" font-size=\"14\">Maximum static error per angle, worst of "
      << (results.modes.empty() ? 0 : results.modes[0].runs.size()) << " seeds: " << results.scenario->name
      << "</text>\n";
  for (int decade = static_cast<int>(log_low); decade <= static_cast<int>(log_high); ++decade) {
    const double y = y_of(std::pow(10.0, decade));
    svg << "<line x1=\"" << left << "\" y1=\"" << y << "\" x2=\"" << left + plot_width << "\" y2=\"" << y
        << "\" stroke=\"#ddd\"/>\n<text x=\"" << left - 8 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">1e"
        << decade << "°</text>\n";
  }
  for (int angle = -180; angle <= 180; angle += 45) {
    const double x = x_of(angle);
    svg << "<line x1=\"" << x << "\" y1=\"" << top << "\" x2=\"" << x << "\" y2=\"" << top + plot_height
        << "\" stroke=\"#eee\"/>\n<text x=\"" << x << "\" y=\"" << top + plot_height + 18
        << "\" text-anchor=\"middle\">" << angle << "°</text>\n";
  }
  svg << "<text x=\"" << left + plot_width / 2 << "\" y=\"" << height - 10
      << "\" text-anchor=\"middle\">rotation angle</text>\n"
      << "<rect x=\"" << left << "\" y=\"" << top << "\" width=\"" << plot_width << "\" height=\"" << plot_height
      << "\" fill=\"none\" stroke=\"black\"/>\n";
  for (std::size_t m = 0; m < results.modes.size(); ++m) {
    std::map<double, double> worst;  // angle -> worst max error over seeds
    for (const auto& run : results.modes[m].runs)
      for (const auto& stop : run.stops) worst[stop.angle_deg] = std::max(worst[stop.angle_deg], stop.max_error_deg);
    const char* colour = colours[m % 3];
    svg << "<polyline fill=\"none\" stroke=\"" << colour << "\" stroke-width=\"1.5\" points=\"";
    for (const auto& [angle, error] : worst) svg << x_of(angle) << ',' << y_of(error) << ' ';
    svg << "\"/>\n";
    for (const auto& [angle, error] : worst)
      svg << "<circle cx=\"" << x_of(angle) << "\" cy=\"" << y_of(error) << "\" r=\"2\" fill=\"" << colour << "\"/>\n";
    const double legend_y = top + 20 + 20 * static_cast<double>(m);
    svg << "<line x1=\"" << left + plot_width + 12 << "\" y1=\"" << legend_y << "\" x2=\"" << left + plot_width + 36
        << "\" y2=\"" << legend_y << "\" stroke=\"" << colour << "\" stroke-width=\"2\"/>\n<text x=\""
        << left + plot_width + 42 << "\" y=\"" << legend_y + 4 << "\">" << runLabel(results.modes[m])
        << "</text>\n";
  }
  const double y05 = y_of(0.05);
  svg << "<line x1=\"" << left << "\" y1=\"" << y05 << "\" x2=\"" << left + plot_width << "\" y2=\"" << y05
      << "\" stroke=\"black\" stroke-dasharray=\"4 3\"/>\n<text x=\"" << left + plot_width + 12 << "\" y=\"" << y05 + 4
      << "\">0.05° (paper)</text>\n</svg>\n";
  std::ofstream(path) << svg.str();
}

}  // namespace rams::bench
