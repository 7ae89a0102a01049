// ctest smoke check of decoder speed: fails when it falls below a loose bound (default the 200 MB/s goal;
// sanitizer builds pass a lower one). Measures process CPU time, so a machine busy with other jobs does not fail it.
// Usage: proto_decoder_speed_smoke [min_MB_per_s]
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "rams/proto/frame_codec.hpp"
#include "streams.hpp"

int main(int argc, char** argv) {
  if (argc > 1 && std::string_view(argv[1]) == "--help") {
    std::puts("usage: proto_decoder_speed_smoke [min_MB_per_s]  (decodes frames for ~0.3 s, fails below the bound)");
    return 0;
  }
  const double min_mb_per_s = argc > 1 ? std::atof(argv[1]) : 200.0;
  using namespace rams::proto;
  const std::vector<uint8_t> stream = bench::deviceStream(4096);
  FrameDecoder decoder;
  uint64_t frames = 0;
  size_t bytes = 0;
  const std::clock_t start = std::clock();
  double seconds = 0;
  while (seconds < 0.3) {
    decoder.feed(stream.data(), stream.size(), [&](const DecodedFrame&) { ++frames; });
    bytes += stream.size();
    seconds = static_cast<double>(std::clock() - start) / CLOCKS_PER_SEC;
  }
  const double mb_per_s = static_cast<double>(bytes) / seconds / 1e6;
  std::printf("frame decoder: %.1f MB/s, %.0f frames/s of CPU time (bound %.1f MB/s), dropped bytes %llu\n", mb_per_s,
              static_cast<double>(frames) / seconds, min_mb_per_s,
              static_cast<unsigned long long>(decoder.stats().dropped_bytes));
  if (decoder.stats().dropped_bytes != 0) return 1;
  return mb_per_s >= min_mb_per_s ? 0 : 1;
}
