#include "rams/host/time_mapper.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace rams::host {
namespace {

constexpr std::int64_t kEpochNs = 1'800'000'000'000'000'000;

TEST(TimeMapper, FollowsLowerEnvelopeAndDrift) {
  TimeMapper mapper;
  std::mt19937 random(1);
  std::exponential_distribution<double> latency_us(1.0 / 800.0);  // mean 0.8 ms, always positive
  const double drift = 50e-6;  // device clock runs 50 ppm fast
  const std::uint64_t start_us = 5'000'000;
  for (std::uint64_t k = 0; k < 60'000; ++k) {  // 60 s at 1 kHz
    const std::uint64_t device_us = start_us + k * 1000;
    const double true_ns = kEpochNs + static_cast<double>(k) * 1e6 / (1.0 + drift);
    const auto host_ns = static_cast<std::int64_t>(true_ns + 200'000 + latency_us(random) * 1000);  // 0.2 ms floor
    EXPECT_FALSE(mapper.observe(device_us, host_ns));
  }
  EXPECT_NEAR(mapper.drift(), drift, 5e-6);
  // The mapping of the last sample is within the latency floor plus ~0.2 ms of the truth.
  const double truth = kEpochNs + 59'999.0 * 1e6 / (1.0 + drift);
  const auto mapped = static_cast<double>(mapper.toUtcNs(start_us + 59'999 * 1000));
  EXPECT_NEAR(mapped - truth, 200'000, 300'000);
}

// A loaded host: the latency floor itself wanders by up to 2 ms from one 2 s window to the next. Early on that
// must not pass for a drift of hundreds of ppm (session 1 showed a clamped 500 ppm from a real device-sim run).
TEST(TimeMapper, WanderingLatencyFloorIsNotDrift) {
  TimeMapper mapper;
  std::mt19937 random(7);
  std::uniform_real_distribution<double> floor_us(200.0, 2200.0);
  const double drift = 20e-6;
  double floor = floor_us(random);
  double worst_early = 0;
  for (std::uint64_t k = 0; k < 60'000; ++k) {  // 60 s at 1 kHz, a new floor every 2 s
    if (k % 2000 == 0) floor = floor_us(random);
    const double true_ns = kEpochNs + static_cast<double>(k) * 1e6 / (1.0 + drift);
    mapper.observe(1'000'000 + k * 1000, static_cast<std::int64_t>(true_ns + floor * 1000));
    if (k < 20'000) worst_early = std::max(worst_early, std::abs(mapper.drift()));
  }
  EXPECT_LT(worst_early, 1e-9);               // no fit before 20 s of minima
  EXPECT_LT(std::abs(mapper.drift()), 150e-6);  // 2 ms of wander over 58 s is at most ~100 ppm of slope
}

TEST(TimeMapper, OutputIsStrictlyIncreasing) {
  TimeMapper mapper;
  mapper.observe(1000, kEpochNs);
  std::int64_t last = mapper.toUtcNs(1000);
  for (std::uint64_t d = 1000; d < 2000; d += 1) {
    mapper.observe(d, kEpochNs + static_cast<std::int64_t>(d - 1000) * 1000 - 500 * static_cast<std::int64_t>(d % 3));
    const std::int64_t now = mapper.toUtcNs(d);
    EXPECT_GT(now, last);
    last = now;
  }
}

TEST(TimeMapper, DeviceClockGoingBackIsAReset) {
  TimeMapper mapper;
  EXPECT_FALSE(mapper.observe(10'000'000, kEpochNs));
  EXPECT_FALSE(mapper.observe(10'001'000, kEpochNs + 1'000'000));
  EXPECT_FALSE(mapper.observe(10'000'500, kEpochNs + 1'100'000));  // within tolerance: reordering, not a reset
  EXPECT_TRUE(mapper.observe(2'000, kEpochNs + 2'000'000));          // rebooted
  EXPECT_EQ(mapper.resets(), 1u);
  const std::int64_t after = mapper.toUtcNs(2'000);
  EXPECT_NEAR(static_cast<double>(after), static_cast<double>(kEpochNs + 2'000'000), 1000.0);
}

// A gateway restart: 3 s of frames waited in the serial link and are read within 3 ms, then live frames follow.
// Mapped once the estimate has settled, the burst keeps the device's 10 ms spacing and its true times, and
// its late arrival does not pass for drift later.
TEST(TimeMapper, BacklogBurstSettlesOnTheLiveFramesAndKeepsDeviceSpacing) {
  TimeMapper mapper;
  const std::uint64_t boot_us = 40'000'000;
  const auto true_ns = [&](std::uint64_t device_us) { return kEpochNs + static_cast<std::int64_t>(device_us - boot_us) * 1000; };
  constexpr std::int64_t kLatencyNs = 300'000;
  const std::int64_t read_at = true_ns(boot_us + 3'000'000);  // when the gateway came back
  std::vector<std::uint64_t> held;
  for (std::uint64_t k = 0; k < 300; ++k) {  // the backlog: 100 Hz, read 10 us apart
    const std::uint64_t device_us = boot_us + k * 10'000;
    mapper.observe(device_us, read_at + static_cast<std::int64_t>(k) * 10'000);
    held.push_back(device_us);
    EXPECT_FALSE(mapper.settled()) << k;  // each frame lowers the line by ~10 ms: still a burst
  }
  for (std::uint64_t k = 300; k < 303; ++k) {  // live again
    const std::uint64_t device_us = boot_us + k * 10'000;
    mapper.observe(device_us, true_ns(device_us) + kLatencyNs);
    held.push_back(device_us);
  }
  EXPECT_TRUE(mapper.settled());
  std::int64_t previous = 0;
  for (const auto device_us : held) {
    const std::int64_t t = mapper.toUtcNs(device_us);
    EXPECT_NEAR(static_cast<double>(t - true_ns(device_us)), kLatencyNs, 100'000) << device_us;
    if (previous != 0) {
      EXPECT_NEAR(static_cast<double>(t - previous), 10'000'000, 1'000) << device_us;
    }
    previous = t;
  }
  for (std::uint64_t k = 303; k < 303 + 3000; ++k) {  // 30 s more of live frames: a drift fit, which must be 0
    const std::uint64_t device_us = boot_us + k * 10'000;
    mapper.observe(device_us, true_ns(device_us) + kLatencyNs);
  }
  EXPECT_NEAR(mapper.drift(), 0.0, 1e-6);
}

TEST(TimeMapper, FirstObservationIsNotSettledAndAResetStartsOver) {
  TimeMapper mapper;
  EXPECT_FALSE(mapper.settled());
  mapper.observe(1'000'000, kEpochNs);
  EXPECT_FALSE(mapper.settled());  // one frame cannot tell a late one from a live one
  mapper.observe(1'010'000, kEpochNs + 10'000'000);
  EXPECT_TRUE(mapper.settled());
  EXPECT_TRUE(mapper.wouldReset(500'000));
  EXPECT_FALSE(mapper.wouldReset(1'009'500));  // within the backwards tolerance
  EXPECT_TRUE(mapper.observe(500'000, kEpochNs + 20'000'000));
  EXPECT_FALSE(mapper.settled());
}

// After a start the first live frames may come late (a loaded host); when a later frame shows a lower latency
// floor the line drops by milliseconds. The output follows it slowly, so successive 10 ms samples stay
// 10 ms +- 0.5 ms apart, and it arrives at the new line within a fraction of a second.
TEST(TimeMapper, ALoweredLineIsFollowedWithoutSqueezingSamples) {
  TimeMapper mapper;
  const std::uint64_t boot_us = 7'000'000;
  const auto true_ns = [&](std::uint64_t device_us) { return kEpochNs + static_cast<std::int64_t>(device_us - boot_us) * 1000; };
  std::int64_t previous = 0;
  double smallest = 1e18, largest = 0;
  for (std::uint64_t k = 0; k < 300; ++k) {
    const std::uint64_t device_us = boot_us + k * 10'000;
    const std::int64_t latency = k < 100 ? 5'000'000 : 300'000;  // 4.7 ms lower from frame 100 on
    mapper.observe(device_us, true_ns(device_us) + latency);
    const std::int64_t t = mapper.toUtcNs(device_us);
    if (previous != 0) {
      smallest = std::min(smallest, static_cast<double>(t - previous));
      largest = std::max(largest, static_cast<double>(t - previous));
    }
    previous = t;
  }
  EXPECT_GE(smallest, 9'499'000);
  EXPECT_LE(largest, 10'001'000);
  EXPECT_NEAR(static_cast<double>(previous - true_ns(boot_us + 299 * 10'000)), 300'000, 10'000);
}

// A gateway restart: the new run's first live frames put the line 6 ms later than the previous run's mapping.
// Continued from the stored mapping, the samples across the restart stay 10 ms +- 0.5 ms apart; a device that
// restarted meanwhile (a line far away) is mapped by the new line at once.
TEST(TimeMapper, ARestartedGatewayContinuesFromTheStoredMapping) {
  const std::uint64_t boot_us = 9'000'000;
  const auto true_ns = [&](std::uint64_t device_us) { return kEpochNs + static_cast<std::int64_t>(device_us - boot_us) * 1000; };
  const double stored_offset = static_cast<double>(kEpochNs) - static_cast<double>(boot_us) * 1000.0 + 300'000.0;
  TimeMapper mapper;
  mapper.continueFrom(static_cast<double>(boot_us + 99 * 10'000), stored_offset);  // the last sample of the old run
  std::int64_t previous = static_cast<std::int64_t>(std::llround(static_cast<double>(boot_us + 99 * 10'000) * 1000.0 + stored_offset));
  for (std::uint64_t k = 100; k < 300; ++k) {
    const std::uint64_t device_us = boot_us + k * 10'000;
    mapper.observe(device_us, true_ns(device_us) + 6'300'000);
    const std::int64_t t = mapper.toUtcNs(device_us);
    EXPECT_NEAR(static_cast<double>(t - previous), 10'000'000, 501'000) << k;
    previous = t;
  }
  EXPECT_TRUE(mapper.continued());
  TimeMapper rebooted;
  rebooted.continueFrom(static_cast<double>(boot_us + 99 * 10'000), stored_offset);
  rebooted.observe(2'000'000, kEpochNs + 5'000'000'000);  // device time far from the stored one
  rebooted.observe(2'010'000, kEpochNs + 5'010'000'000);
  EXPECT_NEAR(static_cast<double>(rebooted.toUtcNs(2'010'000)), static_cast<double>(kEpochNs + 5'010'000'000), 1'000);
}

}  // namespace
}  // namespace rams::host
