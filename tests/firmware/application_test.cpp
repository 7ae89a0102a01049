// The application's command handling and fault reporting, on the host, with the real drivers reading
// the chip models and a fake link that records every frame.
#include "rams/app/application.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <memory>
#include <vector>

#include "device_rig.hpp"
#include "rams/proto/command_limits.hpp"

namespace rams::test {
namespace {
using proto::MessageType;
using proto::ResultCode;

class ApplicationTest : public ::testing::Test, public DeviceRig {};

TEST_F(ApplicationTest, BootSaysHelloWithChipIdsAndMeasuresAtTheOutputRate) {
  boot();
  run(1.0);
  const auto hellos = link.all<proto::Hello>();
  ASSERT_EQ(hellos.size(), 1u);
  EXPECT_EQ(hellos[0].accel_chip_id, 0xED);
  EXPECT_EQ(hellos[0].gyro_chip_id, 0x0F);
  EXPECT_EQ(hellos[0].output_rate_hz, 100.0f);
  size_t samples = 0;
  for (const auto& measurement : link.all<proto::Measurement>()) samples += measurement.count;
  EXPECT_NEAR(static_cast<double>(samples), 100.0, 2.0);
  EXPECT_TRUE(link.all<proto::Fault>().empty());
}

TEST_F(ApplicationTest, WrongChipAtBootIsAFaultAndNoAngleIsSent) {
  bus.adxl355.setIdentity(0xAD, 0x1D, 0x00);
  boot();
  run(0.5);
  const auto faults = link.all<proto::Fault>();
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0].code, proto::FaultCode::accel_lost);
  EXPECT_EQ(faults[0].active, 1);
  EXPECT_EQ(link.all<proto::Hello>().at(0).accel_chip_id, 0);
  EXPECT_TRUE(link.all<proto::Measurement>().empty());
  const uint16_t calibrate = link.command(proto::StartCalibration{});
  run(0.01);
  EXPECT_EQ(link.answer(calibrate), std::make_pair(MessageType::nack, ResultCode::busy));
}

TEST_F(ApplicationTest, FrozenGyroIsDetectedAndRecoveryIsReported) {
  boot();
  run(0.5);
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::frozen);
  run(0.5);
  auto faults = link.all<proto::Fault>();
  ASSERT_GE(faults.size(), 1u);
  EXPECT_EQ(faults[0].code, proto::FaultCode::gyro_lost);
  EXPECT_EQ(faults[0].active, 1);
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::none);
  run(1.5);  // re-initialised within a second
  faults = link.all<proto::Fault>();
  EXPECT_EQ(faults.back().code, proto::FaultCode::gyro_lost);
  EXPECT_EQ(faults.back().active, 0);
  EXPECT_FALSE(link.all<proto::Measurement>().empty());
}

// The device checks set_config against the same ranges as the JSON parser (rams/proto/command_limits.hpp): the
// largest value the server lets through is acked, the next float above it, zero and NaN are nacked.
TEST_F(ApplicationTest, SetConfigRangesAreTheProtocolTables) {
  namespace limits = proto::command_limits;
  namespace fields = proto::config_fields;
  boot();
  run(0.1);
  struct Row {
    uint8_t bit;
    float proto::SetConfig::*field;
    const limits::Range& range;
  };
  const Row rows[] = {
      {fields::stationary_rate_threshold, &proto::SetConfig::stationary_rate_threshold_radps,
       limits::stationary_rate_threshold_radps},
      {fields::stationary_accel_variance, &proto::SetConfig::stationary_accel_variance_m2ps4,
       limits::stationary_accel_variance_m2ps4},
      {fields::min_position_separation, &proto::SetConfig::min_position_separation_rad,
       limits::min_position_separation_rad},
  };
  for (const Row& row : rows) {
    const float largest = static_cast<float>(row.range.maximum);
    for (const auto& [value, accepted] : std::vector<std::pair<float, bool>>{
             {largest, true},
             {std::nextafter(largest, 2 * largest), false},
             {0.0f, false}}) {  // (NaN and flags other than 0/1 never get past the frame codec)
      proto::SetConfig set;
      set.fields = row.bit;
      set.*row.field = value;
      const uint16_t sequence = link.command(set);
      run(0.01);
      EXPECT_EQ(link.answer(sequence).first, accepted ? MessageType::ack : MessageType::nack)
          << row.range.field << " = " << value;
    }
  }
  // Half a turn is the most two calibration stops can be apart; the device once allowed up to 3.2 rad.
  proto::SetConfig beyond_half_turn;
  beyond_half_turn.fields = fields::min_position_separation;
  beyond_half_turn.min_position_separation_rad = 3.15f;
  const uint16_t beyond = link.command(beyond_half_turn);
  run(0.01);
  EXPECT_EQ(link.answer(beyond), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
}

TEST_F(ApplicationTest, CommandsAreAnsweredWithAckOrTheRightNack) {
  boot();
  run(0.1);
  proto::SetConfig too_fast;
  too_fast.fields = proto::config_fields::output_rate;
  too_fast.output_rate_hz = 5000;
  const uint16_t bad_rate = link.command(too_fast);
  proto::SetAxis not_unit;
  not_unit.axis = {1, 1, 0};
  const uint16_t bad_axis = link.command(not_unit);
  const uint16_t zero = link.command(proto::SetZero{});
  const uint16_t cancel = link.command(proto::CancelCalibration{});
  proto::StartCalibration two;
  two.positions_needed = 2;
  const uint16_t too_few = link.command(two);
  const uint16_t calibrate = link.command(proto::StartCalibration{});
  const uint16_t again = link.command(proto::StartCalibration{});
  const uint16_t hello_to_device = link.command(proto::Hello{});
  proto::Ping ping;
  ping.nonce = 77;
  const uint16_t pinged = link.command(ping);
  run(0.01);
  EXPECT_EQ(link.answer(bad_rate), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(bad_axis), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(zero), std::make_pair(MessageType::nack, ResultCode::not_calibrated));
  EXPECT_EQ(link.answer(cancel), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(too_few), std::make_pair(MessageType::nack, ResultCode::invalid_argument));
  EXPECT_EQ(link.answer(calibrate), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_EQ(link.answer(again), std::make_pair(MessageType::nack, ResultCode::busy));
  EXPECT_EQ(link.answer(hello_to_device), std::make_pair(MessageType::nack, ResultCode::unknown_command));
  EXPECT_EQ(link.answer(pinged), std::make_pair(MessageType::ack, ResultCode::ok));
  ASSERT_EQ(link.all<proto::Pong>().size(), 1u);
  EXPECT_EQ(link.all<proto::Pong>()[0].nonce, 77u);
}

TEST_F(ApplicationTest, CalibrationIsStoredWhenAcceptedAndSurvivesAReboot) {
  boot();
  ASSERT_TRUE(calibrate());
  const auto results = link.all<proto::CalibrationResult>();
  ASSERT_EQ(results.size(), 2u);
  EXPECT_EQ(results[0].state, proto::CalibrationState::proposed);
  EXPECT_EQ(results[1].state, proto::CalibrationState::applied);
  EXPECT_EQ(results[1].zero_action, proto::ZeroAction::set_at_first_position) << "no zero before";
  ASSERT_EQ(results[1].accepted, 1);
  EXPECT_FALSE(link.all<proto::CalibrationProgress>().empty());
  proto::Reboot reboot;
  const uint16_t rebooted = link.command(reboot);
  run(0.3);
  EXPECT_EQ(link.answer(rebooted), std::make_pair(MessageType::ack, ResultCode::ok));
  EXPECT_TRUE(application->rebootRequested());
  EXPECT_EQ(platform.reboots, 1);
  boot();
  const proto::Hello hello = link.all<proto::Hello>().back();
  EXPECT_TRUE(hello.flags & proto::hello_flags::axis_valid);
  for (int i = 0; i < 3; ++i) EXPECT_FLOAT_EQ(hello.axis[i], results[1].axis[i]);
  EXPECT_EQ(hello.zero_source, proto::ZeroSource::calibration);
}

TEST_F(ApplicationTest, StorageFailureIsANackAndTheOldSettingsStay) {
  boot();
  run(0.1);
  flash.cutPowerAfter(10);
  proto::SetConfig rate;
  rate.fields = proto::config_fields::output_rate;
  rate.output_rate_hz = 10;
  const uint16_t sequence = link.command(rate);
  run(0.01);
  EXPECT_EQ(link.answer(sequence), std::make_pair(MessageType::nack, ResultCode::storage_error));
  EXPECT_EQ(application->settings().output_rate_hz, 100.0f);
}

TEST_F(ApplicationTest, FullLinkDropsMeasurementsButCountsAndReportsThem) {
  boot();
  run(0.1);
  link.space = 300;  // room for a control frame, not for measurements plus the reserve
  run(1.5);
  EXPECT_GT(application->droppedFrames(), 0u);
  link.space = 1 << 20;
  run(1.1);
  bool reported = false;
  for (const auto& fault : link.all<proto::Fault>()) reported |= fault.code == proto::FaultCode::output_overrun;
  EXPECT_TRUE(reported);
}

TEST_F(ApplicationTest, RawStreamingSendsEverySample) {
  boot();
  proto::SetConfig raw;
  raw.fields = proto::config_fields::raw_streaming;
  raw.raw_streaming = 1;
  link.command(raw);
  run(1.0);
  size_t samples = 0;
  for (const auto& frame : link.all<proto::RawImu>()) samples += frame.count;
  EXPECT_NEAR(static_cast<double>(samples), 1000.0, 10.0);
}

TEST_F(ApplicationTest, ZeroSurvivesARebootAndTheAngleReadsTheSame) {
  boot();
  ASSERT_TRUE(calibrate());
  link.command(proto::SetZero{});
  for (int i = 0; i < 300 && !application->settings().zero_valid; ++i) run(0.1);
  ASSERT_TRUE(application->settings().zero_valid) << "set_zero never became a stored zero";
  // Into a stop well away from the zero, 0.4 s after it was detected.
  int stationary_run = 0;
  for (int i = 0; i < 30000 && stationary_run < 400; ++i)
    run(0.001, [&](const core::AngleOutput<float>& out) {
      stationary_run = out.stationary && std::fabs(out.theta) > 0.15f ? stationary_run + 1 : 0;
    });
  ASSERT_EQ(stationary_run, 400) << "no stationary stop away from the zero";
  const float before = application->lastOutput().theta;

  boot();  // power cut: the same flash, the surface still at that stop
  const proto::Hello hello = link.all<proto::Hello>().back();
  EXPECT_TRUE(hello.flags & proto::hello_flags::zero_valid);
  for (int i = 0; i < 3; ++i) EXPECT_FLOAT_EQ(hello.zero_reference[i], application->settings().zero_reference[i]);
  run(0.6);
  ASSERT_TRUE(application->lastOutput().stationary);
  // The online refits since the calibration are not stored: after the reboot the accepted axis measures, which
  // on the ground test's stops differs from the refined one by up to 0.02 degree 45 degrees from the zero.
  EXPECT_NEAR(application->lastOutput().theta, before, 0.03 * M_PI / 180)
      << "angle " << before * 180 / M_PI << " deg before the reboot";
}

TEST_F(ApplicationTest, SkippedTicksAreCountedAndReported) {
  boot();
  run(1.0);
  EXPECT_EQ(application->skippedSamples(), 0u);
  platform.now += 4000;  // the next tick comes 5 ms after the last: 4 never happened
  run(1.2);
  EXPECT_EQ(application->skippedSamples(), 4u);
  std::vector<proto::Fault> overruns;
  for (const auto& fault : link.all<proto::Fault>())
    if (fault.code == proto::FaultCode::sample_overrun) overruns.push_back(fault);
  ASSERT_EQ(overruns.size(), 1u);
  EXPECT_EQ(overruns[0].count, 4u);
  EXPECT_EQ(overruns[0].active, 1);
}

std::vector<proto::Fault> faultsOf(const RecordingLink& link, proto::FaultCode code) {
  std::vector<proto::Fault> result;
  for (const auto& fault : link.all<proto::Fault>())
    if (fault.code == code) result.push_back(fault);
  return result;
}

// Device times of the measurement samples sent.
std::vector<uint64_t> measurementTimes(const RecordingLink& link) {
  std::vector<uint64_t> times;
  for (const RecordingLink::Frame& frame : link.frames) {
    proto::Measurement measurement;
    if (frame.header.type != MessageType::measurement ||
        !proto::decodePayload(frame.payload.data(), frame.payload.size(), measurement))
      continue;
    for (uint8_t i = 0; i < measurement.count; ++i)
      times.push_back(frame.header.device_time_us + measurement.samples[i].time_offset_us);
  }
  return times;
}

uint64_t faultTime(const RecordingLink& link, proto::FaultCode code, uint8_t active) {
  for (const RecordingLink::Frame& frame : link.frames) {
    proto::Fault fault;
    if (frame.header.type == MessageType::fault &&
        proto::decodePayload(frame.payload.data(), frame.payload.size(), fault) && fault.code == code &&
        fault.active == active)
      return frame.header.device_time_us;
  }
  return 0;
}

TEST_F(ApplicationTest, AccelerometerDataReadyThatStopsIsOneFaultNoAngleThenRecovery) {
  boot();
  runDataReady(1.0);
  EXPECT_TRUE(link.all<proto::Fault>().empty());
  const uint64_t stop_us = platform.now;
  bus.adxl355.setFault(drivers::models::Adxl355Model::Fault::stuck);  // answers, but converts no more
  runDataReady(2.0);
  auto faults = faultsOf(link, proto::FaultCode::accel_lost);
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0].active, 1);
  EXPECT_EQ(faults[0].count, 1u);
  EXPECT_EQ(faults[0].detail, static_cast<uint32_t>(drivers::SensorStatus::no_data_ready));
  const uint64_t raised_us = faultTime(link, proto::FaultCode::accel_lost, 1);
  EXPECT_GT(raised_us, stop_us + 4000);  // 5 silent periods...
  EXPECT_LE(raised_us, stop_us + 6000);  // ...and not much more
  for (uint64_t time : measurementTimes(link)) EXPECT_LT(time, raised_us) << "an angle without an accelerometer";
  EXPECT_TRUE(faultsOf(link, proto::FaultCode::gyro_lost).empty());
  EXPECT_TRUE(faultsOf(link, proto::FaultCode::sample_overrun).empty()) << "the gyroscope kept the clock";

  bus.adxl355.setFault(drivers::models::Adxl355Model::Fault::none);
  const uint64_t back_us = platform.now;
  runDataReady(2.0);
  faults = faultsOf(link, proto::FaultCode::accel_lost);
  ASSERT_EQ(faults.size(), 2u);
  EXPECT_EQ(faults[1].active, 0);
  const auto times = measurementTimes(link);
  ASSERT_FALSE(times.empty());
  EXPECT_GT(times.back(), back_us + 1000000);
  EXPECT_EQ(link.all<proto::Hello>().size(), 1u);
}

TEST_F(ApplicationTest, GyroDataReadyThatStopsKeepsTheDeviceRunningOnTheTimerWithoutAnAngle) {
  boot();
  runDataReady(1.0);
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::stuck);
  const uint64_t samples_before = samples_taken;
  runDataReady(1.0);
  // The timer took over after the 5 silent periods: the application kept running (watchdog, commands).
  EXPECT_GE(samples_taken - samples_before, 990u);
  auto faults = faultsOf(link, proto::FaultCode::gyro_lost);
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0].active, 1);
  EXPECT_EQ(faults[0].detail, static_cast<uint32_t>(drivers::SensorStatus::no_data_ready));
  const uint64_t raised_us = faultTime(link, proto::FaultCode::gyro_lost, 1);
  for (uint64_t time : measurementTimes(link)) EXPECT_LT(time, raised_us);
  proto::Ping ping;
  ping.nonce = 5;
  const uint16_t pinged = link.command(ping);
  runDataReady(0.01);
  EXPECT_EQ(link.answer(pinged), std::make_pair(MessageType::ack, ResultCode::ok));
  bus.bmi088.setFault(drivers::models::Bmi088Model::Fault::none);
  runDataReady(2.0);
  faults = faultsOf(link, proto::FaultCode::gyro_lost);
  ASSERT_EQ(faults.size(), 2u);
  EXPECT_EQ(faults[1].active, 0);
  EXPECT_GT(measurementTimes(link).back(), raised_us + 1000000);
}

// Engine time stays small (rebased every second), so a device up for 30 days still has 1 ms steps:
// after a 30-day gap in the ticks it measures like a twin that never had one.
TEST(ApplicationLongRun, ThirtyDaysOfUptimeKeepMillisecondSteps) {
  // On the heap: two rigs are more than the test thread's stack holds.
  const auto steady_rig = std::make_unique<DeviceRig>(), jumped_rig = std::make_unique<DeviceRig>();
  DeviceRig &steady = *steady_rig, &jumped = *jumped_rig;
  steady.boot();
  jumped.boot();
  ASSERT_TRUE(steady.calibrate());
  ASSERT_TRUE(jumped.calibrate());
  constexpr uint64_t kThirtyDaysUs = 30ull * 86400 * 1000000;
  jumped.platform.now += kThirtyDaysUs;
  std::vector<core::AngleOutput<float>> steady_out, jumped_out;
  steady.run(12, [&](const core::AngleOutput<float>& out) { steady_out.push_back(out); });
  jumped.run(12, [&](const core::AngleOutput<float>& out) { jumped_out.push_back(out); });
  EXPECT_EQ(jumped.application->skippedSamples(), kThirtyDaysUs / 1000);
  bool reported = false;
  for (const auto& fault : jumped.link.all<proto::Fault>())
    reported |= fault.code == proto::FaultCode::sample_overrun && fault.count == kThirtyDaysUs / 1000;
  EXPECT_TRUE(reported);
  int compared = 0, rejected = 0;
  double worst = 0;
  for (size_t i = 0; i < jumped_out.size(); ++i) {
    rejected += (jumped_out[i].status & core::input_rejected) != 0;
    if (i < 4000 || !steady_out[i].stationary || !jumped_out[i].stationary) continue;
    worst = std::max(worst, static_cast<double>(std::fabs(jumped_out[i].theta - steady_out[i].theta)));
    ++compared;
  }
  EXPECT_EQ(rejected, 0) << "samples rejected after the clock passed 30 days";
  EXPECT_GT(compared, 2000);
  EXPECT_LT(worst, 0.01 * M_PI / 180) << "worst difference " << worst * 180 / M_PI << " deg";
}

}  // namespace
}  // namespace rams::test
