// The order, wrap and delays of the uplink's failover over a server list (rams/host/backoff.hpp).
#include <gtest/gtest.h>

#include "rams/host/backoff.hpp"

namespace rams::host {
namespace {

using std::chrono::milliseconds;

void expectStep(const FailoverSchedule::Step& step, std::size_t next, bool round_over) {
  EXPECT_EQ(step.next, next);
  EXPECT_EQ(step.round_over, round_over);
  if (!round_over) {
    EXPECT_EQ(step.delay, milliseconds(0)) << "a switch within a round waits";
  }
}

TEST(FailoverSchedule, NextServerAtOnceWrappingBackoffOncePerFailedRound) {
  Backoff backoff(milliseconds(100), milliseconds(100000));
  FailoverSchedule schedule(3, backoff);
  EXPECT_EQ(schedule.current(), 0u);
  // Round 1: servers 1 and 2 at once, then back to 0 after the backoff's first delay (exactly its minimum).
  expectStep(schedule.sessionEnded(false), 1, false);
  expectStep(schedule.sessionEnded(false), 2, false);
  auto step = schedule.sessionEnded(false);
  expectStep(step, 0, true);
  EXPECT_EQ(step.delay, milliseconds(100));
  // Rounds 2..: the same order; the delay after each full round grows (full jitter: within [min, min * 2^n]).
  for (int round = 1; round <= 5; ++round) {
    expectStep(schedule.sessionEnded(false), 1, false);
    expectStep(schedule.sessionEnded(false), 2, false);
    step = schedule.sessionEnded(false);
    expectStep(step, 0, true);
    EXPECT_GE(step.delay, milliseconds(100));
    EXPECT_LE(step.delay, milliseconds(100 << round));
  }
  EXPECT_EQ(schedule.failovers(), 18u);
}

TEST(FailoverSchedule, AHealthySessionStartsANewRound) {
  Backoff backoff(milliseconds(100), milliseconds(1000));
  FailoverSchedule schedule(2, backoff);
  expectStep(schedule.sessionEnded(false), 1, false);
  // Server 1 served for a while, then died: server 0 at once, although the round had one failure already.
  expectStep(schedule.sessionEnded(true), 0, false);
  // Without a healthy session in between, every second switch waits: servers that accept and then drop the
  // gateway at once (or refuse to store) are not visited in a tight loop.
  const auto step = schedule.sessionEnded(false);
  expectStep(step, 1, true);
  EXPECT_GT(step.delay, milliseconds(0));
}

TEST(FailoverSchedule, OneServerBacksOffAfterEveryFailureAndCountsNoFailover) {
  Backoff backoff(milliseconds(50), milliseconds(50));
  FailoverSchedule schedule(1, backoff);
  for (int i = 0; i < 3; ++i) {
    const auto step = schedule.sessionEnded(i == 1);
    EXPECT_EQ(step.next, 0u);
    EXPECT_TRUE(step.round_over);
    EXPECT_EQ(step.delay, milliseconds(50));
  }
  EXPECT_EQ(schedule.failovers(), 0u);
}

}  // namespace
}  // namespace rams::host
