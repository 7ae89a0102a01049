// Calibration as a transaction on the device: a calibration only proposes an axis; the device keeps measuring
// with the axis and zero it has until the operator accepts; discard, cancel and expiry keep them; the zero
// moves only when asked; a weak result needs "accept anyway"; the positive direction is a stored setting.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "device_rig.hpp"

namespace rams::test {
namespace {
using proto::MessageType;
using proto::ResultCode;

constexpr double kDeg = M_PI / 180;

// A first calibration (0, 40, -40), a hold at -25, then a recalibration started there (-25, 10, 45) and a
// long hold at -25 again. Times at 60 °/s peak: the -25 hold is 10.2..16.2 s, the 10° stop 17.3..19.3 s,
// the 45° stop 20.4..22.4 s, the last hold from 24.6 s on.
sim::MotionProfile recalibrationProfile() {
  sim::MotionProfile profile;
  const double rate = 60 * sim::degree;
  for (const auto& [angle, hold] : {std::pair{0.0, 2.0}, {40.0, 2.0}, {-40.0, 2.0}, {-25.0, 6.0}, {10.0, 2.0},
                                    {45.0, 2.0}, {-25.0, 400.0}})
    profile.add({angle * sim::degree, hold, rate, false});
  return profile;
}

struct Rig : DeviceRig {
  Rig() : DeviceRig(recalibrationProfile()) {}
  void runTo(double seconds) { run(seconds - static_cast<double>(platform.now) * 1e-6); }
  double degreesNow() const { return application->lastOutput().theta / kDeg; }
  uint16_t statusNow() const { return application->lastOutput().status; }
  proto::Hello hello() const { return link.all<proto::Hello>().back(); }
  proto::CalibrationResult lastResult() const { return link.all<proto::CalibrationResult>().back(); }
  // The first calibration accepted (zero at its first stop, 0°), then the recalibration proposed at -25°.
  void calibrateThenProposeAtMinus25() {
    boot();
    ASSERT_TRUE(calibrate());
    runTo(14);
    ASSERT_NEAR(degreesNow(), -25, 0.05);
    link.command(proto::StartCalibration{});
    runTo(18.5);
    // While capturing, the previous axis and zero still measure: the 10° stop reads 10°.
    EXPECT_TRUE(statusNow() & core::calibrating);
    EXPECT_TRUE(statusNow() & core::axis_valid);
    EXPECT_NEAR(degreesNow(), 10, 0.05);
    runTo(30);
    ASSERT_EQ(lastResult().state, proto::CalibrationState::proposed);
    EXPECT_TRUE(statusNow() & core::proposal_pending);
    EXPECT_TRUE(hello().flags & proto::hello_flags::proposal_pending);
  }
  void expectNoSteps() const {
    for (const auto& fault : link.all<proto::Fault>()) EXPECT_NE(fault.code, proto::FaultCode::angle_step);
  }
};

// On the heap: a rig is more than the test thread's stack holds comfortably.
std::unique_ptr<Rig> makeRig() { return std::make_unique<Rig>(); }

TEST(CalibrationTransaction, GivenHeldAtMinus25_WhenRecalibratedAndAcceptedKeepingTheZero_ThenTheReadingIsUnchanged) {
  auto rig = makeRig();
  rig->calibrateThenProposeAtMinus25();
  const proto::Hello before = rig->hello();
  const double reading = rig->degreesNow();
  EXPECT_NEAR(reading, -25, 0.05) << "the proposal changed nothing yet";
  ASSERT_TRUE(rig->accept());
  EXPECT_EQ(rig->lastResult().zero_action, proto::ZeroAction::kept);
  rig->run(2);
  EXPECT_NEAR(rig->degreesNow(), reading, 0.03) << "accepting a new axis moved the zero";
  const proto::Hello after = rig->hello();
  EXPECT_TRUE(after.flags & proto::hello_flags::axis_valid);
  EXPECT_FALSE(after.flags & proto::hello_flags::proposal_pending);
  EXPECT_EQ(after.zero_reference, before.zero_reference);
  EXPECT_EQ(after.axis, rig->lastResult().axis);
  EXPECT_GT(after.axis[0] * before.axis[0] + after.axis[1] * before.axis[1] + after.axis[2] * before.axis[2], 0.99)
      << "a recalibration keeps the positive direction";
  rig->expectNoSteps();
}

TEST(CalibrationTransaction, GivenAProposal_WhenAcceptedWithResetZero_ThenZeroIsTheFirstCalibrationStop) {
  auto rig = makeRig();
  rig->calibrateThenProposeAtMinus25();
  ASSERT_TRUE(rig->accept(proto::accept_flags::reset_zero));
  EXPECT_EQ(rig->lastResult().zero_action, proto::ZeroAction::set_at_first_position);
  rig->run(2);
  EXPECT_NEAR(rig->degreesNow(), 0, 0.03) << "-25° is the first stop of the recalibration";
  EXPECT_EQ(rig->hello().zero_source, proto::ZeroSource::calibration);
}

TEST(CalibrationTransaction, GivenAProposal_WhenDiscarded_ThenThePreviousAxisAndZeroStayOnTheDevice) {
  auto rig = makeRig();
  rig->calibrateThenProposeAtMinus25();
  const proto::Hello before = rig->hello();
  const uint16_t discard = rig->link.command(proto::DiscardCalibration{});
  rig->run(2);
  EXPECT_EQ(rig->link.answer(discard), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_EQ(rig->lastResult().state, proto::CalibrationState::discarded);
  const proto::Hello after = rig->hello();
  EXPECT_EQ(after.axis, before.axis);
  EXPECT_EQ(after.centre, before.centre);
  EXPECT_EQ(after.zero_reference, before.zero_reference);
  EXPECT_FALSE(after.flags & proto::hello_flags::proposal_pending);
  EXPECT_NEAR(rig->degreesNow(), -25, 0.05);
  const uint16_t late = rig->link.command(proto::AcceptCalibration{});
  rig->run(0.01);
  EXPECT_EQ(rig->link.answer(late), std::make_pair(MessageType::nack, ResultCode::no_proposal));
}

TEST(CalibrationTransaction, GivenACalibrationRunning_WhenCancelled_ThenTheDeviceKeepsMeasuringWithItsAxis) {
  auto rig = makeRig();
  rig->boot();
  ASSERT_TRUE(rig->calibrate());
  rig->runTo(14);
  const proto::Hello before = rig->hello();
  rig->link.command(proto::StartCalibration{});
  rig->runTo(18.5);
  const uint16_t cancel = rig->link.command(proto::CancelCalibration{});
  rig->run(0.01);
  EXPECT_EQ(rig->link.answer(cancel), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_EQ(rig->lastResult().reason, proto::CalibrationRejectionCode::cancelled);
  EXPECT_EQ(rig->lastResult().state, proto::CalibrationState::rejected);
  rig->runTo(30);
  EXPECT_NEAR(rig->degreesNow(), -25, 0.05);
  EXPECT_EQ(rig->hello().axis, before.axis);
  EXPECT_EQ(rig->hello().zero_reference, before.zero_reference);
  EXPECT_FALSE(rig->statusNow() & (core::calibrating | core::proposal_pending));
}

TEST(CalibrationTransaction, GivenAProposalNobodyAnswers_WhenItsTimeoutPasses_ThenItExpiresAndNothingChanged) {
  auto rig = makeRig();
  rig->calibrateThenProposeAtMinus25();
  const proto::Hello before = rig->hello();
  rig->run(static_cast<double>(proto::kProposalTimeoutUs) * 1e-6 + 1);
  EXPECT_EQ(rig->lastResult().state, proto::CalibrationState::expired);
  EXPECT_EQ(rig->hello().axis, before.axis);
  EXPECT_FALSE(rig->statusNow() & core::proposal_pending);
  EXPECT_NEAR(rig->degreesNow(), -25, 0.05);
}

TEST(CalibrationTransaction, GivenAWeakResult_WhenAcceptedWithoutAcceptAnyway_ThenItIsRefusedAndStillWaits) {
  // Stops 0, 5 (merged with 0), 40 and 80: an axis, but from merged stops.
  sim::MotionProfile profile;
  for (double angle : {0.0, 5.0, 40.0, 80.0, 30.0}) profile.add({angle * sim::degree, 2.0, 60 * sim::degree, false});
  auto rig = std::make_unique<DeviceRig>(profile);
  rig->boot();
  proto::StartCalibration four;
  four.positions_needed = 4;
  rig->link.command(four);
  rig->run(14);
  const proto::CalibrationResult proposed = rig->link.all<proto::CalibrationResult>().back();
  ASSERT_EQ(proposed.state, proto::CalibrationState::proposed);
  EXPECT_TRUE(proposed.warnings & proto::calibration_warnings::positions_merged);
  EXPECT_TRUE(proto::isWeakCalibration(proposed.warnings));
  const uint16_t plain = rig->link.command(proto::AcceptCalibration{});
  rig->run(0.01);
  EXPECT_EQ(rig->link.answer(plain), std::make_pair(MessageType::nack, ResultCode::needs_confirmation));
  EXPECT_TRUE(rig->application->lastOutput().status & core::proposal_pending);
  EXPECT_FALSE(rig->application->settings().axis_valid);
  EXPECT_TRUE(rig->accept(proto::accept_flags::accept_weak));
  EXPECT_TRUE(rig->application->settings().axis_valid);
}

TEST(CalibrationTransaction, GivenInvert_WhenSet_ThenEveryReadingChangesSignTheZeroStaysAndARebootKeepsIt) {
  auto rig = makeRig();
  rig->boot();
  ASSERT_TRUE(rig->calibrate());
  rig->runTo(14);
  ASSERT_NEAR(rig->degreesNow(), -25, 0.05);
  proto::SetConfig invert;
  invert.fields = proto::config_fields::invert;
  invert.invert = 1;
  const uint16_t sequence = rig->link.command(invert);
  rig->run(0.5);
  EXPECT_EQ(rig->link.answer(sequence), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_TRUE(rig->hello().flags & proto::hello_flags::inverted);
  proto::Measurement last = rig->link.all<proto::Measurement>().back();
  EXPECT_NEAR(last.samples[last.count - 1].angle_rad / kDeg, 25, 0.05);
  rig->boot();  // power cut
  EXPECT_TRUE(rig->hello().flags & proto::hello_flags::inverted);
  rig->run(1);
  last = rig->link.all<proto::Measurement>().back();
  EXPECT_NEAR(last.samples[last.count - 1].angle_rad / kDeg, 25, 0.05);
}

// The device sim's rudder and its neighbours at v_x = 0, ±1e-6, ±1e-3 (where §2.1's v_x >= 0 is decided by
// noise), 10 sensor-noise seeds each, calibrated on the ground test and accepted: every seed reads the same stop
// with the same sign and value.
TEST(CalibrationTransaction, GivenAxesAtVxZero_WhenTenSeedsCalibrateOnTheGroundTest_ThenEverySeedReadsTheSameSign) {
  for (const double vx : {0.0, 1e-6, -1e-6, 1e-3, -1e-3}) {
    double reference = 0;
    for (uint64_t seed = 1; seed <= 10; ++seed) {
      sim::Mounting mounting;
      mounting.axis_in_body = {vx, 0.70710678, 0.70710678};
      auto rig = std::make_unique<DeviceRig>(sim::groundTestProfile(), mounting, seed);
      rig->boot();
      ASSERT_TRUE(rig->calibrate()) << "vx " << vx << " seed " << seed;
      // The first stop after 30 s of device time that is 5 degrees or more from the zero, 0.3 s into it.
      while (rig->platform.now < 30000000) rig->run(0.1);
      int still = 0;
      for (int i = 0; i < 20000 && still < 300; ++i)
        rig->run(0.001, [&](const core::AngleOutput<float>& out) {
          still = out.stationary && std::fabs(out.theta) > 5 * kDeg && !(out.status & core::awaiting_stop) ? still + 1 : 0;
        });
      ASSERT_EQ(still, 300) << "vx " << vx << " seed " << seed << ": no stop away from the zero";
      const double reading = rig->application->lastOutput().theta / kDeg;
      if (seed == 1) reference = reading;
      EXPECT_NEAR(reading, reference, 0.1) << "vx " << vx << " seed " << seed << " (seed 1 read " << reference << ")";
    }
  }
}

}  // namespace
}  // namespace rams::test
