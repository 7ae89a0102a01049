// `ramsctl replay` and `ramsctl simulate` as a user runs them: exit status, message, no half-written output,
// and a simulate -> replay round trip within accuracy bounds.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Outcome {
  int status;
  std::string err;
};

class ReplayCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    // The pid too: the same test run from two checkouts at once shared a directory and failed.
    directory_ = fs::path(::testing::TempDir()) /
                 ("rams-replay-" + std::string(info->name()) + "-" + std::to_string(::getpid()));
    fs::remove_all(directory_);
    fs::create_directories(directory_);
  }
  void TearDown() override { fs::remove_all(directory_); }

  std::string path(const std::string& name) const { return (directory_ / name).string(); }

  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(path(name), std::ios::binary) << text;
    return path(name);
  }

  Outcome ramsctl(const std::string& arguments) const {
    const std::string err = path("stderr.txt");
    const std::string command = std::string(RAMSCTL_PATH) + " " + arguments + " >/dev/null 2>" + err;
    const int raw = std::system(command.c_str());
    std::ifstream in(err);
    std::stringstream text;
    text << in.rdbuf();
    return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, text.str()};
  }

  // Only the given files remain in the directory: no temporary or partial output.
  void expectOnly(std::vector<std::string> names) const {
    names.push_back("stderr.txt");
    for (const auto& entry : fs::directory_iterator(directory_)) {
      const std::string name = entry.path().filename().string();
      EXPECT_NE(std::find(names.begin(), names.end(), name), names.end()) << "unexpected file " << name;
    }
  }

  void expectRejected(const std::string& text, const std::string& message) {
    const std::string input = write("raw.csv", text);
    const Outcome run = ramsctl("replay --input " + input + " --output " + path("angles.csv"));
    EXPECT_EQ(run.status, 2);
    EXPECT_NE(run.err.find(message), std::string::npos) << "stderr was: " << run.err;
    expectOnly({"raw.csv"});
  }

  fs::path directory_;
};

const std::string header = "t,ax,ay,az,gx,gy,gz\n";

TEST_F(ReplayCommand, GivenMalformedFilesThenExit2WithLineNumberAndNothingWritten) {
  expectRejected("", "raw.csv: input is empty");
  expectRejected("t,ax,ay,az,gx,gy\n0,0,0,9.8,0,0\n", "raw.csv: line 1: missing column 'gz'");
  expectRejected(header + "0,0,0,9.8,0,0,0\n0.001,0,zero,9.8,0,0,0\n", "line 3: column 'ay': 'zero' is not a number");
  expectRejected(header + "0,0,0,9.8,0,0,0\n0.001,0,0,9.8,0,0,0\n0.001,0,0,9.8,0,0,0\n", "line 4: time 0.001 s is not after");
  expectRejected(header + "0,0,0,9.8,0,0,0\n0.001,0,0,NaN,0,0,0\n", "line 3: column 'az': 'NaN' is not a finite number");
}

TEST_F(ReplayCommand, GivenBadUsageThenExit2WithReason) {
  const std::string input = write("raw.csv", header + "0,0,0,9.8,0,0,0\n");
  EXPECT_EQ(ramsctl("replay --output " + path("a.csv")).status, 2);
  Outcome run = ramsctl("replay --input " + input + " --output " + path("a.csv") + " --mode fancy");
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("unknown --mode 'fancy'"), std::string::npos) << run.err;
  run = ramsctl("replay --input " + input + " --output " + path("a.csv") + " --axis 1,2");
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("--axis needs three numbers"), std::string::npos) << run.err;
  run = ramsctl("replay --input " + path("missing.csv") + " --output " + path("a.csv"));
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("missing.csv: cannot open"), std::string::npos) << run.err;
  run = ramsctl("replay --input " + input + " --output " + path("a.csv") + " --bogus");
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("unknown option '--bogus'"), std::string::npos) << run.err;
  expectOnly({"raw.csv"});
  EXPECT_EQ(ramsctl("replay --help").status, 0);
  EXPECT_EQ(ramsctl("--help").status, 0);
  EXPECT_EQ(ramsctl("frobnicate").status, 2);
}

// Rows t,a,g for a file that never rests; rate(t) is the gyro reading (rad/s) in B. The specific force is
// gravity as seen from B turning at +1 rad/s about z (R(t, z)ᵀ g x̂, the engine's convention): consistent with a
// spin of +1 rad/s about z, which improved mode's moving accelerometer update checks.
template <class Rate> std::string neverStill(double seconds, Rate rate) {
  std::string text = header;
  for (int k = 0; k < static_cast<int>(seconds * 1000); ++k) {
    const double t = k * 1e-3;
    const auto g = rate(t);
    text += std::to_string(t) + "," + std::to_string(9.8 * std::cos(t)) + "," + std::to_string(-9.8 * std::sin(t)) +
            ",0," + std::to_string(g[0]) + "," + std::to_string(g[1]) + "," + std::to_string(g[2]) + "\n";
  }
  return text;
}

struct Rates {
  double x, y, z;
  double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

TEST_F(ReplayCommand, GivenNoSingleAxisRotationThenRefusedSayingSo) {
  // Turning about x, then about y: rotation, but about no single axis.
  expectRejected(neverStill(2.0, [](double t) { return t < 1 ? Rates{1, 0, 0} : Rates{0, 1, 0}; }),
                 "not about a single axis");
  // Never still (the accelerometer turns) but the gyroscope shows no rotation.
  expectRejected(neverStill(2.0, [](double) { return Rates{0, 0, 0}; }), "shows no rotation");
}

TEST_F(ReplayCommand, GivenSpinWithoutStopsThenGyroAxisAndZeroAtFirstSampleOrZeroAt) {
  // Spinning steadily at 1 rad/s about z, never still: the axis is z (signed by the first move), θ = t.
  const std::string input = write("raw.csv", neverStill(2.0, [](double) { return Rates{0, 0, 1}; }));
  Outcome run = ramsctl("replay --input " + input + " --output " + path("angles.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("principal direction"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("angle zero at the first sample"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("\"v\":[0.0,0.0,1.0]"), std::string::npos) << run.err;
  std::ifstream in(path("angles.csv"));
  std::string line, last;
  std::getline(in, line);
  while (std::getline(in, line)) last = line;
  std::stringstream cells(last);
  std::vector<double> row;
  for (std::string cell; std::getline(cells, cell, ',');) row.push_back(std::stod(cell));
  ASSERT_GE(row.size(), 5u);
  EXPECT_NEAR(row[3], 1.999 * 180 / 3.14159265358979323846, 0.05);  // angle_unwrapped_deg
  // --zero-at: zero at the row at 1 s instead.
  run = ramsctl("replay --input " + input + " --output " + path("zero.csv") + " --zero-at 1.0");
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("(--zero-at)"), std::string::npos) << run.err;
  EXPECT_EQ(run.err.find("angle zero at the first sample"), std::string::npos) << run.err;
  std::ifstream zeroed(path("zero.csv"));
  std::getline(zeroed, line);
  while (std::getline(zeroed, line)) {
    std::stringstream c(line);
    std::vector<double> r;
    for (std::string cell; std::getline(c, cell, ',');) r.push_back(std::stod(cell));
    if (std::abs(r[0] - 1.0) < 1e-9) {
      EXPECT_NEAR(r[1], 0.0, 1e-6);
    }
    last = line;
  }
  std::stringstream tail(last);
  row.clear();
  for (std::string cell; std::getline(tail, cell, ',');) row.push_back(std::stod(cell));
  EXPECT_NEAR(row[3], 0.999 * 180 / 3.14159265358979323846, 0.05);
  run = ramsctl("replay --input " + input + " --output " + path("late.csv") + " --zero-at 9");
  EXPECT_EQ(run.status, 2);
  EXPECT_NE(run.err.find("after the file's last row"), std::string::npos) << run.err;
}

struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  int column(const std::string& name) const {
    for (std::size_t i = 0; i < columns.size(); ++i)
      if (columns[i] == name) return static_cast<int>(i);
    return -1;
  }
};

Table readTable(const std::string& file) {
  Table table;
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  std::stringstream head(line);
  for (std::string cell; std::getline(head, cell, ',');) table.columns.push_back(cell);
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream cells(line);
    for (std::string cell; std::getline(cells, cell, ',');) row.push_back(std::stod(cell));
    table.rows.push_back(row);
  }
  return table;
}

// Static RMSE (°) of replay against the simulator's truth, over stationary rows from 0.2 s into each stop.
double staticRmse(const Table& raw, const Table& angles) {
  const int truth = raw.column("theta_true_deg"), still = raw.column("stationary_true");
  const int angle = angles.column("angle_deg");
  double sum = 0, start = 0;
  std::size_t count = 0;
  for (std::size_t k = 0; k < raw.rows.size(); ++k) {
    if (raw.rows[k][still] == 0) continue;
    if (k == 0 || raw.rows[k - 1][still] == 0) start = raw.rows[k][0];
    if (raw.rows[k][0] - start < 0.2) continue;
    double error = std::fmod(angles.rows[k][angle] - raw.rows[k][truth] + 540.0, 360.0) - 180.0;
    sum += error * error;
    ++count;
  }
  return count ? std::sqrt(sum / count) : INFINITY;
}

TEST_F(ReplayCommand, GivenSimulatedRecordingThenReplayFollowsTheTruth) {
  const std::string raw = path("raw.csv");
  Outcome run = ramsctl("simulate --output " + raw + " --seed 3 --axis 0.8070,-0.5864,0.0698 --rate-deg-s 60");
  ASSERT_EQ(run.status, 0) << run.err;
  const Table recording = readTable(raw);
  ASSERT_GT(recording.rows.size(), 40000u);
  for (const std::string mode : {"improved", "paper", "cao"}) {
    const std::string out = path("angles-" + mode + ".csv");
    run = ramsctl("replay --input " + raw + " --output " + out + " --mode " + mode);
    ASSERT_EQ(run.status, 0) << mode << ": " << run.err;
    EXPECT_NE(run.err.find("\"positions_used\""), std::string::npos) << run.err;
    const Table angles = readTable(out);
    ASSERT_EQ(angles.rows.size(), recording.rows.size());
    ASSERT_EQ(angles.columns[0], "t");
    ASSERT_EQ(angles.columns[1], "angle_deg");
    ASSERT_EQ(angles.columns[2], "stationary");
    const double rmse = staticRmse(recording, angles);
    // Bounds three times looser than the §7 targets (0.01° improved, 0.02° paper) and the paper's cao figure.
    const double bound = mode == "improved" ? 0.03 : (mode == "paper" ? 0.06 : 0.3);
    EXPECT_LT(rmse, bound) << mode;
  }
  // A known axis skips the estimation and gives the same accuracy.
  run = ramsctl("replay --input " + raw + " --output " + path("given.csv") + " --axis 0.8070,-0.5864,0.0698");
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("\"source\":\"--axis\""), std::string::npos) << run.err;
  EXPECT_LT(staticRmse(recording, readTable(path("given.csv"))), 0.03);
}

TEST_F(ReplayCommand, GivenSmoothThenEveryRowIsWrittenSmoothedAndSaidSo) {
  const std::string raw = path("raw.csv");
  Outcome run = ramsctl("simulate --output " + raw + " --seed 4 --axis 0.8070,-0.5864,0.0698 --rate-deg-s 60");
  ASSERT_EQ(run.status, 0) << run.err;
  const Table recording = readTable(raw);
  run = ramsctl("replay --smooth --input " + raw + " --output " + path("smooth.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("smoothed offline (--smooth)"), std::string::npos) << run.err;
  const Table angles = readTable(path("smooth.csv"));
  ASSERT_EQ(angles.rows.size(), recording.rows.size());
  EXPECT_LT(staticRmse(recording, angles), 0.03);
}

// A simulated §7 recording made rough as a cheap logger writes it: every 7th row (143 Hz), held rows, a 64 ms gap.
TEST_F(ReplayCommand, GivenRoughLoggerFileThenReplayFollowsTheTruthAndSaysWhatItRepaired) {
  const std::string raw = path("raw.csv");
  Outcome run = ramsctl("simulate --output " + raw + " --seed 5 --axis 0.8070,-0.5864,0.0698");
  ASSERT_EQ(run.status, 0) << run.err;
  std::ifstream in(raw);
  std::string head, line;
  std::getline(in, head);
  std::vector<std::string> lines;
  while (std::getline(in, line)) lines.push_back(line);
  // The IMU values are the columns after t (1..6) in simulate's output; held rows repeat them.
  const auto imuPart = [](const std::string& row) {
    std::vector<std::string> cells;
    std::stringstream c(row);
    for (std::string cell; std::getline(c, cell, ',');) cells.push_back(cell);
    return cells;
  };
  std::string rough = head + "\n", rough_truth;
  std::vector<std::string> previous;
  int held = 0, kept = 0;
  const std::size_t gap_start = lines.size() * 6 / 10;
  for (std::size_t k = 0; k < lines.size(); k += 7) {
    if (k >= gap_start && k < gap_start + 64) continue;
    std::vector<std::string> cells = imuPart(lines[k]);
    if (held > 0) {
      for (int i = 1; i <= 6; ++i) cells[static_cast<std::size_t>(i)] = previous[static_cast<std::size_t>(i)];
      --held;
    } else if (++kept % 53 == 0) {
      held = 2;
    }
    previous = cells;
    std::string row;
    for (std::size_t i = 0; i < cells.size(); ++i) row += (i ? "," : "") + cells[i];
    rough += row + "\n";
  }
  const std::string input = write("rough.csv", rough);
  run = ramsctl("replay --input " + input + " --output " + path("angles.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("held rows"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("gaps of up to 100 ms were filled in"), std::string::npos) << run.err;
  const Table recording = readTable(input);
  const Table angles = readTable(path("angles.csv"));
  ASSERT_EQ(angles.rows.size(), recording.rows.size());
  EXPECT_LT(staticRmse(recording, angles), 0.03);  // 3x the §7 target, as the clean round trip
}

// --accel-bias-walk-ug: the datasheet's accelerometer bias walk, in µg/√s. It changes sigma_deg only (its drift
// since the zero, walk² (t - t₀) / r²), never an angle; the summary says which walk was used.
TEST_F(ReplayCommand, GivenAccelBiasWalkThenSigmaGrowsByItsDriftSinceTheZeroAndAnglesStay) {
  const std::string raw = path("raw.csv");
  Outcome run = ramsctl("simulate --output " + raw + " --seed 6 --axis 0.8070,-0.5864,0.0698");
  ASSERT_EQ(run.status, 0) << run.err;
  run = ramsctl("replay --input " + raw + " --output " + path("default.csv"));
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("\"accel_bias_walk\":{\"source\":\"default (ADXL355 floor)\",\"ug_sqrt_s\":1.0"),
            std::string::npos)
      << run.err;
  run = ramsctl("replay --input " + raw + " --output " + path("still.csv") + " --accel-bias-walk-ug 0");
  ASSERT_EQ(run.status, 0) << run.err;
  run = ramsctl("replay --input " + raw + " --output " + path("walking.csv") + " --accel-bias-walk-ug=100");
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.err.find("\"accel_bias_walk\":{\"source\":\"--accel-bias-walk-ug\",\"ug_sqrt_s\":100.0"),
            std::string::npos)
      << run.err;
  const Table still = readTable(path("still.csv")), walking = readTable(path("walking.csv")),
              nominal = readTable(path("default.csv"));
  ASSERT_EQ(still.rows.size(), walking.rows.size());
  const int angle = still.column("angle_deg"), sigma = still.column("sigma_deg");
  for (std::size_t k = 0; k < still.rows.size(); ++k) ASSERT_EQ(still.rows[k][angle], walking.rows[k][angle]) << k;
  // At the last row: 100 µg/√s over (t - t₀), the zero read at the first stop (t₀ within the first 3 s), on a
  // horizontal hinge (r = g): (1e-4 rad)² per second more variance than with no walk.
  const std::vector<double>& last_still = still.rows.back();
  const std::vector<double>& last_walking = walking.rows.back();
  const double t = last_still[0];
  const double radians = 3.14159265358979323846 / 180;
  const double added = (std::pow(last_walking[sigma] * radians, 2) - std::pow(last_still[sigma] * radians, 2)) / 1e-8;
  EXPECT_GT(added, t - 3);
  EXPECT_LT(added, t * 1.01);
  // The default (1 µg/√s) lies between, 10⁴ times closer to no walk in variance.
  EXPECT_GE(nominal.rows.back()[sigma], last_still[sigma]);
  EXPECT_LT(nominal.rows.back()[sigma], last_walking[sigma] / 5);

  for (const std::string bad : {"-1", "lots", "1e9", "inf"}) {
    run = ramsctl("replay --input " + raw + " --output " + path("bad.csv") + " --accel-bias-walk-ug " + bad);
    EXPECT_EQ(run.status, 2) << bad;
    EXPECT_NE(run.err.find("--accel-bias-walk-ug '" + bad + "': needs the accelerometer bias random walk in µg/√s"),
              std::string::npos)
        << run.err;
  }
  EXPECT_FALSE(fs::exists(path("bad.csv")));
}

}  // namespace
