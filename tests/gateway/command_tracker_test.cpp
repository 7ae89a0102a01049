#include "rams/host/command_tracker.hpp"

#include <gtest/gtest.h>

#include "rams/proto/device_messages.hpp"

namespace rams::host {
namespace {

namespace json = proto::json;
using std::chrono::steady_clock;

// The tracker only tells devices apart by their link's address; these stand for two links.
alignas(8) const char kLinkA = 0, kLinkB = 0;
const DeviceLink* const linkA = reinterpret_cast<const DeviceLink*>(&kLinkA);
const DeviceLink* const linkB = reinterpret_cast<const DeviceLink*>(&kLinkB);

PendingCommand command(const char* id, const DeviceLink* link, json::CommandKind kind, std::uint16_t sequence,
                       steady_clock::time_point deadline) {
  return PendingCommand{id, link, "RAMS-1", kind, sequence, false, deadline};
}

TEST(CommandTracker, AckFinishesNackFailsAndOnlyTheMatchingDeviceAndSequenceCount) {
  const auto now = steady_clock::now();
  CommandTracker tracker;
  tracker.add(command("a", linkA, json::CommandKind::set_axis, 7, now + std::chrono::seconds(5)));
  tracker.add(command("b", linkA, json::CommandKind::reboot, 8, now + std::chrono::seconds(5)));
  EXPECT_FALSE(tracker.answer(linkB, 7, true, 0, now));  // another device's sequence 7
  EXPECT_FALSE(tracker.answer(linkA, 9, true, 0, now));
  const auto done = tracker.answer(linkA, 7, true, 0, now);
  ASSERT_TRUE(done);
  EXPECT_EQ(done->outcome.id, "a");
  EXPECT_EQ(done->outcome.state, json::CommandState::done);
  EXPECT_TRUE(done->refresh_hello);  // the axis is in the hello
  const auto failed = tracker.answer(linkA, 8, false, static_cast<std::uint8_t>(proto::ResultCode::busy), now);
  ASSERT_TRUE(failed);
  EXPECT_EQ(failed->outcome.state, json::CommandState::failed);
  EXPECT_EQ(failed->outcome.code, "busy");
  EXPECT_FALSE(failed->refresh_hello);
  EXPECT_EQ(tracker.pending(), 0u);
}

TEST(CommandTracker, CalibrateWaitsForItsResultAfterTheAck) {
  const auto now = steady_clock::now();
  CommandTracker tracker;
  tracker.add(command("cal", linkA, json::CommandKind::calibrate, 3, now + std::chrono::seconds(5)));
  const auto acknowledged = tracker.answer(linkA, 3, true, 0, now);
  ASSERT_TRUE(acknowledged);
  EXPECT_EQ(acknowledged->outcome.state, json::CommandState::acknowledged);
  EXPECT_FALSE(tracker.answer(linkA, 3, true, 0, now));  // a second ack is nobody's
  // The deadline is now the calibration's: not expired after the command's own 5 s.
  EXPECT_TRUE(tracker.expire(now + std::chrono::seconds(6)).empty());
  const auto* calibration = tracker.activeCalibration(linkA);
  ASSERT_NE(calibration, nullptr);
  EXPECT_EQ(tracker.activeCalibration(linkB), nullptr);
  const auto outcome = tracker.finishCalibration(*calibration, "ok", "axis proposed");
  EXPECT_EQ(outcome.id, "cal");
  EXPECT_EQ(outcome.state, json::CommandState::done);
  EXPECT_EQ(tracker.activeCalibration(linkA), nullptr);
}

TEST(CommandTracker, DeadlinesLinkDownAndStop) {
  const auto now = steady_clock::now();
  CommandTracker tracker;
  tracker.add(command("soon", linkA, json::CommandKind::zero, 1, now + std::chrono::seconds(1)));
  tracker.add(command("late", linkA, json::CommandKind::zero, 2, now + std::chrono::seconds(9)));
  tracker.add(command("other", linkB, json::CommandKind::zero, 1, now + std::chrono::seconds(9)));
  const auto expired = tracker.expire(now + std::chrono::seconds(2));
  ASSERT_EQ(expired.size(), 1u);
  EXPECT_EQ(expired[0].id, "soon");
  EXPECT_EQ(expired[0].state, json::CommandState::timed_out);
  EXPECT_EQ(tracker.timedOut(), 1u);
  const auto down = tracker.failDevice(linkA, "device_disconnected", "gone");
  ASSERT_EQ(down.size(), 1u);
  EXPECT_EQ(down[0].id, "late");
  EXPECT_EQ(down[0].code, "device_disconnected");
  const auto stopping = tracker.failAll("gateway_stopping", "bye");
  ASSERT_EQ(stopping.size(), 1u);
  EXPECT_EQ(stopping[0].id, "other");
  EXPECT_EQ(tracker.pending(), 0u);
}

}  // namespace
}  // namespace rams::host
