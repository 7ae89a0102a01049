// Replay speed (target >= 3 million samples/s single-threaded in improved mode). The engine update loop
// and the CSV parsing path are measured separately, then the whole in-memory replay.
//   --smoke-min-rate=R   no Google Benchmark: time the improved-mode loop once (thread CPU time) and exit 1
//                        below R samples/s
#include <benchmark/benchmark.h>

#include <time.h>

#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "csv_format.hpp"
#include "imu_csv.hpp"
#include "rams/sim/simulator.hpp"
#include "replay.hpp"

namespace {

using namespace rams;

struct Recording {
  std::vector<core::ImuSample<double>> samples;
  Eigen::Vector3d axis;
  std::string csv;
};

// §7 protocol with ADXL355/BMI088 noise: the realistic mix of stops and moves.
const Recording& recording() {
  static const Recording data = [] {
    Recording r;
    sim::ImuSimulator<double> simulator(sim::Mounting::table4(3), sim::SensorErrorModel::adxl355Bmi088(),
                                        sim::MotionProfile::section7(), 1);
    r.axis = simulator.axisTrue();
    sim::SimSample<double> sample;
    r.csv = "t,ax,ay,az,gx,gy,gz\n";
    while (simulator.next(sample)) {
      r.samples.push_back(sample.imu);
      ramsctl::appendImuFields(r.csv, sample.imu);
      r.csv.push_back('\n');
    }
    return r;
  }();
  return data;
}

core::AngleEngineParams<double> paramsFor(core::EstimatorMode mode) {
  core::AngleEngineParams<double> params;
  params.mode = mode;
  return params;
}

void engineUpdate(benchmark::State& state, core::EstimatorMode mode) {
  const Recording& r = recording();
  const auto params = paramsFor(mode);
  const auto axis = ramsctl::axisFromVector(r.axis);
  double sink = 0;
  for (auto _ : state) {
    ramsctl::runWithAxis(r.samples, params, axis,
                         [&](const core::ImuSample<double>&, const core::AngleOutput<double>& out) { sink += out.theta; });
  }
  benchmark::DoNotOptimize(sink);
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(r.samples.size()));
}

void BM_EngineUpdateImproved(benchmark::State& state) { engineUpdate(state, core::EstimatorMode::improved); }
void BM_EngineUpdatePaper(benchmark::State& state) { engineUpdate(state, core::EstimatorMode::paper); }
void BM_EngineUpdateCao(benchmark::State& state) { engineUpdate(state, core::EstimatorMode::cao); }

void BM_CsvParse(benchmark::State& state) {
  const Recording& r = recording();
  std::vector<core::ImuSample<double>> samples;
  for (auto _ : state) {
    samples.clear();
    ramsctl::ImuCsvParser parser(samples);
    // Fed in 1 MiB chunks like readImuCsvFile.
    const std::string_view text = r.csv;
    for (std::size_t i = 0; i < text.size(); i += 1 << 20) parser.feed(text.substr(i, 1 << 20));
    if (!parser.finish()) state.SkipWithError(parser.error().c_str());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(r.samples.size()));
  state.SetBytesProcessed(state.iterations() * static_cast<int64_t>(r.csv.size()));
}

// Everything replay does except the disk: parse, estimate the axis (pass 1), angles (pass 2), format output.
void BM_ReplayInMemory(benchmark::State& state) {
  const Recording& r = recording();
  const auto params = paramsFor(core::EstimatorMode::improved);
  std::vector<core::ImuSample<double>> samples;
  std::string out;
  for (auto _ : state) {
    samples.clear();
    ramsctl::ImuCsvParser parser(samples);
    parser.feed(r.csv);
    parser.finish();
    const auto calibration = ramsctl::calibrateOffline(samples, params);
    out.clear();
    ramsctl::runWithAxis(samples, params, calibration.axis,
                         [&](const core::ImuSample<double>& sample, const core::AngleOutput<double>& angle) {
                           ramsctl::appendNumber(out, sample.t, 12);
                           out.push_back(',');
                           ramsctl::appendNumber(out, angle.theta, 9);
                           out += angle.stationary ? ",1\n" : ",0\n";
                         });
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(r.samples.size()));
}

BENCHMARK(BM_EngineUpdateImproved)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EngineUpdatePaper)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EngineUpdateCao)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CsvParse)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ReplayInMemory)->Unit(benchmark::kMillisecond);

double threadCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

int smoke(double min_rate) {
  const Recording& r = recording();
  const auto params = paramsFor(core::EstimatorMode::improved);
  const auto axis = ramsctl::axisFromVector(r.axis);
  double sink = 0;
  // CPU time of this thread: the CI machine is shared, wall time would measure the neighbours.
  const double start = threadCpuSeconds();
  ramsctl::runWithAxis(r.samples, params, axis,
                       [&](const core::ImuSample<double>&, const core::AngleOutput<double>& out) { sink += out.theta; });
  const double seconds = threadCpuSeconds() - start;
  const double rate = static_cast<double>(r.samples.size()) / seconds;
  std::printf("improved-mode engine: %.0f samples/s (%zu samples, checksum %.3f); bound %.0f\n", rate,
              r.samples.size(), sink, min_rate);
  return rate >= min_rate ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    constexpr const char* flag = "--smoke-min-rate=";
    if (std::strncmp(argv[i], flag, std::strlen(flag)) == 0) return smoke(std::atof(argv[i] + std::strlen(flag)));
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 2;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
