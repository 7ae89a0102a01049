// Google Benchmark of the framed JSON codec on columnar measurement batches.
//   bench/proto_json/run <build_dir> <results_dir>     (release build; see bench/run)
//   proto_json_bench --smoke                           (ctest: checks the 64,000 samples/s floor)
#include <benchmark/benchmark.h>

#include <ctime>
#include <cstdio>
#include <cstring>
#include <random>

#include "rams/proto/json/codec.hpp"

namespace {

using namespace rams::proto::json;

constexpr double kRequiredSamplesPerSecond = 1000.0 * 64;  // 1 kHz x 64 devices

// Smoke floor on one core's CPU time (the machine is shared, so wall time would measure the neighbours).
// Release measures ~1,000,000 samples/s parsing and ~4,800,000 serializing; the floor is ~3x below the
// parse figure. ASan+UBSan (the ci preset) cost about 10x, so there the floor is half the system's need.
#if defined(__SANITIZE_ADDRESS__)
constexpr double kSmokeFloor = kRequiredSamplesPerSecond / 2;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
constexpr double kSmokeFloor = kRequiredSamplesPerSecond / 2;
#else
constexpr double kSmokeFloor = 320000;
#endif
#else
constexpr double kSmokeFloor = 320000;
#endif

MeasurementBatch makeBatch(std::size_t count) {
  std::mt19937_64 random(1);
  std::uniform_real_distribution<double> angle(-0.5, 0.5), sigma(1e-5, 1e-3), bias(-1e-3, 1e-3);
  MeasurementBatch batch{"RAMS-0001A7", 123456, {}};
  batch.samples.reserve(count);
  std::int64_t t = 1765584000000000000;
  for (std::size_t i = 0; i < count; ++i) {
    batch.samples.push(t += 1000000, angle(random), sigma(random), i % 7 == 0, bias(random), 3);
  }
  return batch;
}

void serializeBatch(benchmark::State& state) {
  const MeasurementBatch batch = makeBatch(static_cast<std::size_t>(state.range(0)));
  std::string buffer;
  std::size_t bytes = 0;
  for (auto _ : state) {
    buffer.clear();
    serializeTo(buffer, batch);
    bytes += buffer.size();
    benchmark::DoNotOptimize(buffer.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  state.counters["bytes_per_sample"] = static_cast<double>(buffer.size()) / static_cast<double>(state.range(0));
}

void parseBatch(benchmark::State& state) {
  const std::string text = serialize(makeBatch(static_cast<std::size_t>(state.range(0))));
  for (auto _ : state) {
    ParseResult result = parseMessage(text);
    if (!std::holds_alternative<Message>(result)) state.SkipWithError("parse failed");
    benchmark::DoNotOptimize(result);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * state.range(0));
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * text.size()));
}

void parseAck(benchmark::State& state) {
  const std::string text = serialize(Ack{"RAMS-0001A7", 123456});
  for (auto _ : state) {
    ParseResult result = parseMessage(text);
    benchmark::DoNotOptimize(result);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}

BENCHMARK(serializeBatch)->Arg(10)->Arg(100)->Arg(1000)->Arg(4096);
BENCHMARK(parseBatch)->Arg(10)->Arg(100)->Arg(1000)->Arg(4096);
BENCHMARK(parseAck);

double threadCpuSeconds() {
  timespec now{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) + 1e-9 * static_cast<double>(now.tv_nsec);
}

// Samples per CPU second for `work` run for about 0.3 s of CPU time.
template <class Work>
double samplesPerSecond(Work&& work) {
  const double start = threadCpuSeconds();
  std::size_t samples = 0;
  double seconds = 0;
  while (seconds < 0.3) {
    samples += work();
    seconds = threadCpuSeconds() - start;
  }
  return static_cast<double>(samples) / seconds;
}

int smoke() {
  const MeasurementBatch batch = makeBatch(100);
  const std::string text = serialize(batch);
  std::string buffer;
  const double serialize_rate = samplesPerSecond([&] {
    buffer.clear();
    serializeTo(buffer, batch);
    return batch.samples.size();
  });
  const double parse_rate = samplesPerSecond([&] {
    const ParseResult result = parseMessage(text);
    return std::holds_alternative<Message>(result) ? batch.samples.size() : 0;
  });
  std::printf("per CPU second: serialize %.0f samples/s, parse %.0f samples/s (smoke floor %.0f, system needs %.0f)\n",
              serialize_rate, parse_rate, kSmokeFloor, kRequiredSamplesPerSecond);
  return serialize_rate >= kSmokeFloor && parse_rate >= kSmokeFloor ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc == 2 && std::strcmp(argv[1], "--smoke") == 0) return smoke();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
