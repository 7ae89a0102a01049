#pragma once
// Deterministic random numbers for the simulator: the same seed gives the same integer stream on the
// host and on the Cortex-M4F (xoshiro128** uses 32-bit operations only). Normal deviates go through
// libm's log/sin/cos, so host (glibc) and target (newlib) agree to within an ULP, not bit for bit.
#include <cmath>
#include <cstdint>

namespace rams::sim {

class Xoshiro128 {
 public:
  explicit Xoshiro128(uint64_t seed) {
    // splitmix64 spreads any seed (also 0) over the 128-bit state.
    for (int i = 0; i < 4; i += 2) {
      const uint64_t word = splitmix(seed);
      state_[i] = static_cast<uint32_t>(word);
      state_[i + 1] = static_cast<uint32_t>(word >> 32);
    }
  }

  uint32_t next() {
    const uint32_t result = rotl(state_[1] * 5u, 7) * 9u;
    const uint32_t shifted = state_[1] << 9;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= shifted;
    state_[3] = rotl(state_[3], 11);
    return result;
  }

 private:
  static uint32_t rotl(uint32_t x, int k) { return (x << k) | (x >> (32 - k)); }
  static uint64_t splitmix(uint64_t& x) {
    uint64_t z = (x += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  uint32_t state_[4]{};
};

// Uniform and standard-normal deviates in Scalar S. 24-bit uniforms are exact in float and double,
// never 0 or 1, so the Box-Muller logarithm is always finite (tails are cut at 5.9 sigma).
template <class S>
class NormalGenerator {
 public:
  explicit NormalGenerator(uint64_t seed) : bits_(seed) {}

  S uniform() { return (static_cast<S>(bits_.next() >> 8) + S(0.5)) * S(1.0 / 16777216.0); }

  // +1 or -1 with equal probability.
  S sign() { return (bits_.next() & 0x80000000u) ? S(-1) : S(1); }

  S normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    const S radius = std::sqrt(S(-2) * std::log(uniform()));
    const S phase = S(6.283185307179586) * uniform();
    spare_ = radius * std::sin(phase);
    has_spare_ = true;
    return radius * std::cos(phase);
  }

 private:
  Xoshiro128 bits_;
  S spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace rams::sim
