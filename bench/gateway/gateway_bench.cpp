// Gateway throughput without the network: device frames decoded and committed to the outbox per second, and
// the outbox drain rate after an outage (read in seq order, acknowledged cumulatively, as the uplink does).
// usage: rams-bench-gateway [--frames N] [--batch N] [--smoke MIN_FRAMES_PER_CPU_S MIN_DRAIN_BATCHES_PER_CPU_S]
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "rams/host/outbox.hpp"
#include "rams/proto/frame_codec.hpp"
#include "rams/proto/json/codec.hpp"

namespace {
using namespace rams;
double cpuSeconds() { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; }
double wallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

int main(int argc, char** argv) {
  std::size_t frames = 20000, batch_samples = 100;
  double min_ingest = 0, min_drain = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--frames" && i + 1 < argc) frames = std::strtoul(argv[++i], nullptr, 10);
    else if (flag == "--batch" && i + 1 < argc) batch_samples = std::strtoul(argv[++i], nullptr, 10);
    else if (flag == "--smoke" && i + 2 < argc) min_ingest = std::atof(argv[++i]), min_drain = std::atof(argv[++i]);
    else {
      std::fprintf(stderr, "usage: rams-bench-gateway [--frames N] [--batch N] [--smoke MIN_FRAMES_PER_S MIN_DRAIN_BATCHES_PER_S]\n");
      return 2;
    }
  }
  // The byte stream of `frames` measurement frames, 8 samples each (the device's USB stream).
  std::vector<std::uint8_t> stream;
  std::uint8_t frame[proto::kMaxFrameSize];
  for (std::size_t k = 0; k < frames; ++k) {
    proto::FrameHeader header;
    header.sequence = static_cast<std::uint16_t>(k);
    header.device_time_us = 1'000'000 + k * 8000;
    proto::Measurement measurement;
    measurement.count = 8;
    for (std::size_t i = 0; i < 8; ++i) {
      measurement.samples[i].time_offset_us = static_cast<std::uint32_t>(i * 1000);
      measurement.samples[i].angle_rad = 0.001f * static_cast<float>(k % 1000);
      measurement.samples[i].sigma_rad = 1e-4f;
    }
    const std::size_t size = proto::encodeFrame(header, measurement, frame, sizeof frame);
    stream.insert(stream.end(), frame, frame + size);
  }
  const auto dir = std::filesystem::temp_directory_path() / ("rams-bench-gateway-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  host::Outbox outbox(host::OutboxOptions{dir / "outbox.sqlite", 1ull << 32, false,
                                                [](const std::string& device, std::uint64_t seq) {
                                                  return proto::json::serialize(proto::json::MeasurementBatch{device, seq, {}});
                                                }});
  const std::string device = "RAMS-BENCH-0001";
  proto::FrameDecoder decoder;
  proto::json::MeasurementBatch batch;
  batch.device = device;
  std::string payload;
  std::uint64_t samples = 0;
  auto commit = [&] {
    outbox.append(device, static_cast<std::uint32_t>(batch.samples.size()), [&](std::uint64_t seq) {
      batch.seq = seq;
      payload.clear();
      proto::json::serializeTo(payload, batch);
      return payload;
    });
    batch.samples = {};
  };
  double cpu = cpuSeconds(), wall = wallSeconds();
  decoder.feed(stream.data(), stream.size(), [&](const proto::DecodedFrame& decoded) {
    proto::Measurement measurement;
    if (!proto::decodePayload(decoded, measurement)) return;
    for (std::size_t i = 0; i < measurement.count; ++i) {
      const auto& s = measurement.samples[i];
      batch.samples.push(static_cast<std::int64_t>((decoded.header.device_time_us + s.time_offset_us) * 1000), s.angle_rad,
                         s.sigma_rad, (s.flags & proto::kMeasurementStationary) != 0, s.bias_radps, s.status);
      ++samples;
    }
    if (batch.samples.size() >= batch_samples) commit();
  });
  if (batch.samples.size() > 0) commit();
  const double ingest_cpu = cpuSeconds() - cpu, ingest_wall = wallSeconds() - wall;
  const std::uint64_t stored_batches = outbox.storedBatches();

  cpu = cpuSeconds(), wall = wallSeconds();
  std::uint64_t drained = 0, last = 0;
  for (;;) {
    const auto next = outbox.batchesAfter(device, last, 16);  // what the uplink reads per round
    if (next.empty()) break;
    for (const auto& b : next) drained += b.payload.size() > 0, last = b.seq;
    outbox.acknowledge(device, last);
  }
  const double drain_cpu = cpuSeconds() - cpu, drain_wall = wallSeconds() - wall;
  std::filesystem::remove_all(dir);

  const double frames_per_s = static_cast<double>(frames) / ingest_cpu;
  const double batches_per_s = static_cast<double>(drained) / drain_cpu;
  std::printf("| measure (outbox synchronous=NORMAL, %zu samples per batch) | per CPU s | per wall s |\n", batch_samples);
  std::printf("|---|---|---|\n");
  std::printf("| frames decoded + committed to the outbox (8 samples each) | %.0f | %.0f |\n", frames_per_s,
              static_cast<double>(frames) / ingest_wall);
  std::printf("| samples decoded + committed | %.0f | %.0f |\n", static_cast<double>(samples) / ingest_cpu,
              static_cast<double>(samples) / ingest_wall);
  std::printf("| outbox drain after an outage: batches read + acknowledged | %.0f | %.0f |\n", batches_per_s,
              static_cast<double>(drained) / drain_wall);
  std::printf("| outbox drain: samples | %.0f | %.0f |\n", static_cast<double>(samples) / drain_cpu,
              static_cast<double>(samples) / drain_wall);
  if (drained != stored_batches || outbox.storedBatches() != 0) {
    std::fprintf(stderr, "drained %llu of %llu batches\n", static_cast<unsigned long long>(drained),
                 static_cast<unsigned long long>(stored_batches));
    return 1;
  }
  if (frames_per_s < min_ingest || batches_per_s < min_drain) {
    std::fprintf(stderr, "below the smoke bounds (%.0f frames/s, %.0f batches/s)\n", min_ingest, min_drain);
    return 1;
  }
  return 0;
}
