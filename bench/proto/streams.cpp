#include "streams.hpp"

#include "rams/proto/frame_codec.hpp"

namespace rams::proto::bench {

std::vector<uint8_t> deviceStream(size_t frames) {
  std::vector<uint8_t> stream;
  uint8_t wire[kMaxFrameSize];
  FrameHeader header;
  Measurement measurement;
  measurement.count = kMaxMeasurementSamples;
  RawImu raw;
  raw.count = kMaxRawImuSamples;
  for (size_t i = 0; i < frames; ++i) {
    header.sequence = static_cast<uint16_t>(i);
    header.device_time_us = 1'000'000 + i * 8000;
    size_t size = 0;
    if (i % 4 == 3) {
      for (size_t k = 0; k < raw.count; ++k) {
        raw.samples[k] = {static_cast<uint32_t>(k * 1000), {0.01f * k, -0.2f, 9.8f}, {0.001f, 0.002f * k, 0.3f}};
      }
      size = encodeFrame(header, raw, wire, sizeof wire);
    } else {
      for (size_t k = 0; k < measurement.count; ++k) {
        measurement.samples[k] = {static_cast<uint32_t>(k * 1000), 0.001f * static_cast<float>(i + k), 1e-4f,
                                  2e-5f, 0x0003, static_cast<uint8_t>(k & 1u)};
      }
      size = encodeFrame(header, measurement, wire, sizeof wire);
    }
    stream.insert(stream.end(), wire, wire + size);
  }
  return stream;
}

}  // namespace rams::proto::bench
