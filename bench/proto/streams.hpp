// Byte streams the benchmarks decode: what a device sends at full tilt.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace rams::proto::bench {

// `frames` frames: 8-sample measurement frames with a raw_imu frame every 4th (a raw-streaming device).
std::vector<uint8_t> deviceStream(size_t frames);

}  // namespace rams::proto::bench
