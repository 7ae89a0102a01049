// rams-bench-accuracy: every scenario of scenarios.hpp, modes improved/paper/cao and improved with replay --smooth,
// over several seeds.
// Prints a markdown table, writes CSV files and Fig. 11-like SVGs; with --check-factor F exits 1 when an
// improved-mode median (or a paper-mode claim in the paper's setting) exceeds F times its target.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>

#include "report.hpp"

namespace {

constexpr const char* help = R"(usage: rams-bench-accuracy [--output DIR] [--seeds N] [--quick] [--scenario NAME]
                           [--check-factor F]
  --output DIR       where summary.md, summary.csv, runs.csv, stops.csv and fig11-*.svg go (default: .)
  --seeds N          seeds 1..N per scenario and mode (default 10)
  --quick            -60..60° sweeps instead of -180..180° (the CI smoke version)
  --scenario NAME    only scenarios whose name contains NAME
  --check-factor F   exit 1 if an improved-mode median exceeds F x its target, or paper mode misses F x the
                     paper's claims in the paper's own setting (default: report only)
)";

int usage(const char* message) {
  std::fprintf(stderr, "rams-bench-accuracy: %s\n%s", message, help);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace rams;
  std::string output = ".";
  std::string filter;
  int seeds = 10;
  bool quick = false;
  double check_factor = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string_view argument = argv[i];
    const bool has_value = i + 1 < argc;
    if (argument == "--help") {
      std::fputs(help, stdout);
      return 0;
    } else if (argument == "--quick") {
      quick = true;
    } else if (argument == "--output" && has_value) {
      output = argv[++i];
    } else if (argument == "--scenario" && has_value) {
      filter = argv[++i];
    } else if (argument == "--seeds" && has_value) {
      seeds = std::atoi(argv[++i]);
      if (seeds < 1 || seeds > 1000) return usage("--seeds needs 1..1000");
    } else if (argument == "--check-factor" && has_value) {
      check_factor = std::atof(argv[++i]);
      if (!(check_factor > 0)) return usage("--check-factor needs a positive number");
    } else {
      return usage(("unknown or incomplete argument " + std::string(argument)).c_str());
    }
  }
  std::error_code error;
  std::filesystem::create_directories(output, error);
  if (error) return usage(("cannot create " + output).c_str());

  const auto started = std::chrono::steady_clock::now();
  const std::vector<bench::Scenario> all = bench::scenarios(quick);
  std::vector<bench::ScenarioRuns> results;
  for (const auto& scenario : all) {
    if (scenario.name.find(filter) == std::string::npos) continue;
    bench::ScenarioRuns scenario_runs{&scenario, {}};
    for (auto mode : {core::EstimatorMode::improved, core::EstimatorMode::paper, core::EstimatorMode::cao})
      scenario_runs.modes.push_back({mode, false, {}, {}});
    scenario_runs.modes.push_back({core::EstimatorMode::improved, true, {}, {}});
    for (int seed = 1; seed <= seeds; ++seed) {
      Eigen::Vector3d axis_true;
      const auto stream = bench::simulate(scenario, static_cast<uint64_t>(seed), axis_true);
      for (auto& mode_runs : scenario_runs.modes) {
        mode_runs.seeds.push_back(static_cast<uint64_t>(seed));
        mode_runs.runs.push_back(bench::evaluate(scenario, stream, axis_true, mode_runs.mode, mode_runs.smooth));
      }
    }
    std::fprintf(stderr, "bench accuracy: %s done (%d seeds)\n", scenario.name.c_str(), seeds);
    results.push_back(std::move(scenario_runs));
  }
  if (results.empty()) return usage("no scenario matches --scenario");

  const std::string table = bench::markdownTable(results);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  std::printf("%s\n(%d seeds, %s profiles, %.1f s)\n", table.c_str(), seeds, quick ? "quick" : "full", seconds);
  std::ofstream(output + "/summary.md") << table;
  bench::writeCsv(results, output);
  for (const auto& scenario_runs : results)
    bench::writeSvg(scenario_runs, output + "/fig11-" + scenario_runs.scenario->name + ".svg");

  if (check_factor > 0) {
    const auto failures = bench::checkTargets(results, check_factor);
    for (const auto& failure : failures) std::fprintf(stderr, "bench accuracy: FAILED %s\n", failure.c_str());
    if (!failures.empty()) return 1;
    std::fprintf(stderr, "bench accuracy: all bounds met (targets x %.1f)\n", check_factor);
  }
  return 0;
}
