// Google Benchmark of the binary device codec (bench/proto/run). Goal: decoder >= 200 MB/s of frames.
#include <benchmark/benchmark.h>

#include "rams/proto/frame_codec.hpp"
#include "rams/host/codec.hpp"
#include "streams.hpp"

using namespace rams::proto;

namespace {

void BM_FrameDecoder(benchmark::State& state) {
  const std::vector<uint8_t> stream = bench::deviceStream(4096);
  const size_t chunk = static_cast<size_t>(state.range(0));
  FrameDecoder decoder;
  uint64_t frames = 0;
  for (auto _ : state) {
    for (size_t at = 0; at < stream.size(); at += chunk) {
      const size_t n = std::min(chunk, stream.size() - at);
      decoder.feed(stream.data() + at, n, [&](const DecodedFrame& frame) { frames += frame.payload_size != 0; });
    }
  }
  benchmark::DoNotOptimize(frames);
  if (decoder.stats().frames != frames) state.SkipWithError("frames lost");
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * stream.size()));
  state.counters["frames/s"] = benchmark::Counter(static_cast<double>(frames), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FrameDecoder)->Arg(64)->Arg(4096);  // USB CDC packet size, a large read

// Decoding plus parsing every payload into its struct (what the gateway does).
void BM_FrameDecoderAndPayload(benchmark::State& state) {
  const std::vector<uint8_t> stream = bench::deviceStream(4096);
  FrameDecoder decoder;
  float sum = 0;
  for (auto _ : state) {
    decoder.feed(stream.data(), stream.size(), [&](const DecodedFrame& frame) {
      if (Measurement m; decodePayload(frame, m)) sum += m.samples[0].angle_rad;
      else if (RawImu r; decodePayload(frame, r)) sum += r.samples[0].accel[2];
    });
  }
  benchmark::DoNotOptimize(sum);
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * stream.size()));
}
BENCHMARK(BM_FrameDecoderAndPayload);

void BM_HostStreamDecoder(benchmark::State& state) {
  const std::vector<uint8_t> stream = bench::deviceStream(4096);
  rams::host::StreamDecoder decoder;
  size_t frames = 0;
  for (auto _ : state) frames += decoder.feed(stream).size();
  benchmark::DoNotOptimize(frames);
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * stream.size()));
}
BENCHMARK(BM_HostStreamDecoder);

void BM_EncodeMeasurementFrame(benchmark::State& state) {
  Measurement m;
  m.count = kMaxMeasurementSamples;
  for (size_t k = 0; k < m.count; ++k) m.samples[k] = {static_cast<uint32_t>(k * 1000), 0.5f, 1e-4f, 2e-5f, 3, 1};
  uint8_t wire[kMaxFrameSize];
  FrameHeader header;
  size_t bytes = 0;
  for (auto _ : state) {
    ++header.sequence;
    bytes += encodeFrame(header, m, wire, sizeof wire);
    benchmark::DoNotOptimize(wire);
  }
  state.SetBytesProcessed(static_cast<int64_t>(bytes));
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_EncodeMeasurementFrame);

void BM_Crc32c(benchmark::State& state) {
  std::vector<uint8_t> data(256);
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<uint8_t>(i * 7);
  uint32_t crc = 0;
  for (auto _ : state) {
    crc ^= crc32c(data.data(), data.size());
    benchmark::DoNotOptimize(crc);
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * data.size()));
}
BENCHMARK(BM_Crc32c);

}  // namespace

BENCHMARK_MAIN();
