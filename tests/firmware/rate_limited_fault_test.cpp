#include "rams/app/rate_limited_fault.hpp"

#include <gtest/gtest.h>

namespace rams::app {
namespace {

TEST(RateLimitedFault, OneReportPerIntervalCarryingTheLatestCount) {
  RateLimitedFault fault(false);
  EXPECT_FALSE(fault.due(0, 5'000'000));      // unchanged count: nothing to say
  EXPECT_FALSE(fault.due(3, 500'000));        // within the first second since boot
  EXPECT_TRUE(fault.due(4, 1'000'000));
  EXPECT_FALSE(fault.due(9, 1'999'999));      // a burst costs one report per second
  EXPECT_TRUE(fault.due(9, 2'000'000));       // the next one carries the count reached meanwhile
  EXPECT_FALSE(fault.due(9, 9'000'000));
}

TEST(RateLimitedFault, FirstAtOnceThenRateLimited) {
  RateLimitedFault fault(true);
  EXPECT_TRUE(fault.due(1, 10));  // the first angle step is news at once
  EXPECT_FALSE(fault.due(2, 500'000));
  EXPECT_TRUE(fault.due(2, 1'000'010));
}

}  // namespace
}  // namespace rams::app
