#pragma once
// Aggregation over seeds and the outputs: markdown table, CSV files, Fig. 11-like SVG per scenario.
#include <string>
#include <vector>

#include "evaluation.hpp"

namespace rams::bench {

struct ModeRuns {
  core::EstimatorMode mode;
  bool smooth = false;  // pass 2 as replay --smooth
  std::vector<uint64_t> seeds;
  std::vector<RunResult> runs;  // one per seed
};

// The mode as the tables name it: "improved", "paper", "cao", "improved --smooth".
std::string runLabel(const ModeRuns& runs);

struct ScenarioRuns {
  const Scenario* scenario;
  std::vector<ModeRuns> modes;
};

struct Statistic {
  double median = NAN;
  double worst = NAN;    // the highest, or the lowest where lower is worse (coverage); infinite if one was rejected
  double lowest = NAN;   // over the accepted runs
  double highest = NAN;  // over the accepted runs
};

// Over the runs whose calibration was accepted; a rejected run makes `worst` infinite.
Statistic staticRmse(const ModeRuns& runs);
Statistic staticMax(const ModeRuns& runs);
Statistic dynamicRmse(const ModeRuns& runs);
Statistic axisError(const ModeRuns& runs);
Statistic coverage(const ModeRuns& runs);  // worst = the lowest
Statistic nees(const ModeRuns& runs);      // worst = the highest; honest needs lowest and highest in [0.5, 2]
Statistic unmarkedJumps(const ModeRuns& runs);

// Checks of the targets (improved mode, median) and of the paper's claims (paper mode in its own setting),
// each bound multiplied by factor. Returns the failures as readable lines; empty when all pass.
std::vector<std::string> checkTargets(const std::vector<ScenarioRuns>& results, double factor);

std::string markdownTable(const std::vector<ScenarioRuns>& results);
void writeCsv(const std::vector<ScenarioRuns>& results, const std::string& directory);
void writeSvg(const ScenarioRuns& results, const std::string& path);

}  // namespace rams::bench
