// The sample step, output batching and fault reporting. The commands are in command_handler.cpp, the
// calibration's answers in calibration_transaction.cpp.
#include "rams/app/application.hpp"

#include <cmath>
#include <new>

#include "rams/app/engine_settings.hpp"

namespace rams::app {
namespace {
void copyText(proto::TextField& field, const char* text) {
  field.fill('\0');
  for (size_t i = 0; i < field.size() && text[i] != '\0'; ++i) {
    const char c = text[i];
    field[i] = (c >= 0x20 && c <= 0x7E) ? c : '?';
  }
}

bool finite(float value) { return std::isfinite(value); }

}  // namespace

Application::Application(Platform& platform, ByteLink& link, drivers::SpiBus& bus, SettingsFlash& flash,
                         const DeviceIdentity& identity, CycleCounter cycle_counter)
    : platform_(platform),
      link_(link),
      store_(flash),
      sensors_(bus),
      identity_(identity),
      cycle_counter_(cycle_counter),
      engine_(engineParams(Settings{})) {}

template <class Message>
bool Application::send(const Message& message, uint64_t time_us, size_t reserve) {
  uint8_t frame[proto::kMaxFrameSize];
  proto::FrameHeader header;
  header.sequence = sequence_;
  header.device_time_us = time_us;
  const size_t size = proto::encodeFrame(header, message, frame, sizeof frame);
  if (size == 0) return false;  // our own message out of range: a bug, never sent half-valid
  if (link_.writeSpace() < size + 1 + reserve) {
    ++dropped_frames_;
    return false;
  }
  // A leading delimiter ends whatever line noise came before, so one bad byte costs at most one frame.
  const uint8_t delimiter = 0;
  link_.write(&delimiter, 1);
  link_.write(frame, size);
  ++sequence_;
  return true;
}

void Application::sendHello() {
  proto::Hello hello;
  copyText(hello.serial_number, identity_.serial_number);
  copyText(hello.firmware_version, identity_.firmware_version);
  hello.accel_chip_id = sensors_.accelChipId();
  hello.gyro_chip_id = sensors_.gyroChipId();
  namespace flags = proto::hello_flags;
  hello.flags = static_cast<uint8_t>((settings_.axis_valid ? flags::axis_valid : 0) |
                                     (settings_.zero_valid ? flags::zero_valid : 0) |
                                     (settings_.raw_streaming ? flags::raw_streaming : 0) |
                                     (settings_.invert ? flags::inverted : 0) |
                                     (engine_.proposalPending() ? flags::proposal_pending : 0) |
                                     (engine_.calibrationProgress().active ? flags::calibrating : 0));
  hello.zero_source = static_cast<proto::ZeroSource>(settings_.zero_source);
  hello.sample_rate_hz = kSampleRateHz;
  hello.output_rate_hz = kSampleRateHz / static_cast<float>(decimation());
  for (int i = 0; i < 3; ++i) {
    hello.axis[i] = settings_.axis[i];
    hello.centre[i] = settings_.centre[i];
    hello.zero_reference[i] = settings_.zero_reference[i];
  }
  send(hello, now_us_);
}

void Application::sendFault(proto::FaultCode code, bool active, uint32_t count, uint32_t detail) {
  proto::Fault fault;
  fault.code = code;
  fault.active = active ? 1 : 0;
  fault.count = count;
  fault.detail = detail;
  send(fault, now_us_);
}

// The engine is rebuilt in place: it is several KiB, too big for a temporary on the 8 KiB stack.
void Application::resetEngine(const core::AngleEngineParams<float>& params) {
  engine_.~AngleEngine();
  new (&engine_) core::AngleEngine<float>(params);
}

void Application::applySettings(uint8_t positions_needed) {
  sensors_.setCalibration(settings_.accel, settings_.gyro);
  resetEngine(engineParams(settings_, positions_needed));
  zero_save_pending_ = false;
  if (settings_.axis_valid) {
    engine_.setAxis(axisFromSettings(settings_));
    if (settings_.zero_valid) {
      core::ZeroReference<float> zero;
      zero.accel = core::Vector3<float>(settings_.zero_reference[0], settings_.zero_reference[1],
                                        settings_.zero_reference[2]);
      zero.valid = true;
      engine_.restoreZero(zero);
    }
  }
  decimation_counter_ = 0;
}

// Ticks that never reached sample() show as a gap in its times; counted and reported at most once a second.
void Application::countSkippedTicks() {
  if (have_last_sample_ && now_us_ - last_sample_us_ >= kSamplePeriodUs * 3 / 2) {
    const uint64_t periods = (now_us_ - last_sample_us_ + kSamplePeriodUs / 2) / kSamplePeriodUs;
    const uint64_t total = skipped_samples_ + (periods - 1);
    skipped_samples_ = total > 0xFFFFFFFFu ? 0xFFFFFFFFu : static_cast<uint32_t>(total);
    // A batch never spans a gap: its 32-bit time offsets could not say how long the gap was.
    sendMeasurementBatch();
    sendRawBatch();
  }
  have_last_sample_ = true;
  last_sample_us_ = now_us_;
  if (skip_fault_.due(skipped_samples_, now_us_)) sendFault(proto::FaultCode::sample_overrun, true, skipped_samples_, 0);
}

void Application::saveZeroWhenFinal() {
  if (!zero_save_pending_) return;
  const core::ZeroReference<float> zero = engine_.zeroReference();
  if (!zero.valid) return;
  zero_save_pending_ = false;
  settings_.zero_valid = 1;
  settings_.zero_source = static_cast<uint32_t>(pending_zero_source_);
  for (int i = 0; i < 3; ++i) settings_.zero_reference[i] = zero.accel[i];
  if (!persist()) {
    sendFault(proto::FaultCode::settings_write_failed, true, ++settings_write_failures_, proto::settings_write::zero);
  }
  sendHello();  // the new zero and its source, for every host
}

// Keeps engine time below 2 s (see engineTime): the origin moves in whole seconds, exact in float.
void Application::rebaseEngineTime() {
  const uint64_t since_origin = now_us_ - time_origin_us_;
  if (since_origin < 2 * kEngineTimeRebaseUs) return;
  const uint64_t seconds = since_origin / kEngineTimeRebaseUs - 1;
  time_origin_us_ += seconds * kEngineTimeRebaseUs;
  engine_.rebaseTime(static_cast<float>(seconds));
}

bool Application::persist() { return store_.save(settings_); }

void Application::boot() {
  now_us_ = platform_.nowMicroseconds();
  boot_us_ = now_us_;
  const LoadResult loaded = store_.load(settings_);
  applySettings();
  sensors_.start();
  sendHello();
  const ResetCause cause = platform_.resetCause();
  if (cause == ResetCause::watchdog) sendFault(proto::FaultCode::watchdog_reset, true, 1, 0);
  if (loaded == LoadResult::corrupt) sendFault(proto::FaultCode::settings_corrupt, true, 1, 0);
  reportSensorHealth();
}

void Application::reportSensorHealth() {
  if (sensors_.accelHealth() != reported_accel_) {
    reported_accel_ = sensors_.accelHealth();
    sendFault(proto::FaultCode::accel_lost, reported_accel_ == SensorHealth::lost, sensors_.accelLosses(),
              static_cast<uint32_t>(sensors_.accelStatus()));
  }
  if (sensors_.gyroHealth() != reported_gyro_) {
    reported_gyro_ = sensors_.gyroHealth();
    sendFault(proto::FaultCode::gyro_lost, reported_gyro_ == SensorHealth::lost, sensors_.gyroLosses(),
              static_cast<uint32_t>(sensors_.gyroStatus()));
  }
}

uint32_t Application::decimation() const {
  const float rate = settings_.output_rate_hz;
  if (!(rate > 0)) return 1000;
  const float ratio = std::round(kSampleRateHz / rate);
  return ratio < 1 ? 1 : (ratio > 1000 ? 1000 : static_cast<uint32_t>(ratio));
}

// About 50 measurement frames per second at most: batches grow with the output rate.
uint8_t Application::batchSize() const {
  const uint32_t output_rate = 1000 / decimation();
  const uint32_t size = (output_rate + 49) / 50;
  return static_cast<uint8_t>(size < 1 ? 1 : (size > proto::kMaxMeasurementSamples ? proto::kMaxMeasurementSamples : size));
}

void Application::sample(uint64_t now_us) {
  now_us_ = now_us;
  if (reboot_pending_) {
    if (now_us_ >= reboot_at_us_ && !reboot_requested_) {
      reboot_requested_ = true;
      platform_.reboot();  // the target resets here; the host restarts the application itself
    }
    return;
  }
  platform_.kickWatchdog();
  countSkippedTicks();
  CorrectedSample corrected;
  const bool valid = sensors_.read(corrected);
  reportSensorHealth();
  if (!valid) {
    // No angle without both sensors: the batch in progress goes out, then silence until they are back.
    sendMeasurementBatch();
    return;
  }
  if (!have_time_origin_) {
    have_time_origin_ = true;
    time_origin_us_ = now_us_;
  }
  rebaseEngineTime();
  const uint32_t start = cycle_counter_ ? cycle_counter_() : 0;
  core::ImuSample<float> imu;
  imu.t = engineTime(now_us_ - time_origin_us_);
  imu.accel = core::Vector3<float>(corrected.accel[0], corrected.accel[1], corrected.accel[2]);
  imu.gyro = core::Vector3<float>(corrected.gyro[0], corrected.gyro[1], corrected.gyro[2]);
  const core::AngleOutput<float> output = engine_.update(imu);
  if (cycle_counter_) {
    const uint32_t cost = cycle_counter_() - start;
    cost_.last = cost;
    cost_.max = cost > cost_.max ? cost : cost_.max;
    cost_.total += cost;
    ++cost_.samples;
  }
  last_output_ = output;
  saveZeroWhenFinal();
  reportCalibration();
  expireProposal();
  reportSteps();
  addMeasurement(output);
  if (settings_.raw_streaming) addRaw(corrected);
  if (overrun_fault_.due(dropped_frames_, now_us_)) sendFault(proto::FaultCode::output_overrun, true, dropped_frames_, 0);
}

void Application::sample(const SampleTiming& timing) {
  sensors_.setDataReady(timing.accel_alive, timing.gyro_alive);
  sample(timing.time_us);
}

void Application::addMeasurement(const core::AngleOutput<float>& output) {
  if (++decimation_counter_ < decimation()) return;
  decimation_counter_ = 0;
  if (measurement_.count == 0) measurement_time_us_ = now_us_;
  proto::MeasurementSample& sample = measurement_.samples[measurement_.count++];
  sample.time_offset_us = static_cast<uint32_t>(now_us_ - measurement_time_us_);
  // Inverted: θ (and the bias along v) are measured about −v; the engine keeps the calibrated sign.
  const float sign = settings_.invert ? -1.0f : 1.0f;
  sample.angle_rad = finite(output.theta) ? sign * output.theta : 0;
  sample.sigma_rad = finite(output.sigma) ? output.sigma : 0;
  sample.bias_radps = finite(output.bias_along_axis) ? sign * output.bias_along_axis : 0;
  sample.status = output.status;
  sample.flags = output.stationary ? proto::kMeasurementStationary : 0;
  if (measurement_.count >= batchSize()) sendMeasurementBatch();
}

void Application::sendMeasurementBatch() {
  if (measurement_.count == 0) return;
  if (send(measurement_, measurement_time_us_, kControlReserve)) {
    ++output_counts_.measurement_frames;
    output_counts_.measurement_samples += measurement_.count;
  }
  measurement_.count = 0;
}

void Application::sendRawBatch() {
  if (raw_.count == 0) return;
  send(raw_, raw_time_us_, kControlReserve);
  raw_.count = 0;
}

void Application::addRaw(const CorrectedSample& corrected) {
  if (raw_.count == 0) raw_time_us_ = now_us_;
  proto::RawImuSample& sample = raw_.samples[raw_.count++];
  sample.time_offset_us = static_cast<uint32_t>(now_us_ - raw_time_us_);
  for (int i = 0; i < 3; ++i) {
    sample.accel[i] = corrected.accel[i];
    sample.gyro[i] = corrected.gyro[i];
  }
  if (raw_.count >= proto::kMaxRawImuSamples) sendRawBatch();
}

// Steps are rare and each one matters: the first is reported at once, later ones at most once a second.
void Application::reportSteps() {
  const uint32_t steps = engine_.steps();
  if (!step_fault_.due(steps, now_us_)) return;
  const float microradians = engine_.lastStep() * 1e6f;
  sendFault(proto::FaultCode::angle_step, true, steps,
            microradians >= 4.0e9f ? 0xFFFFFFFFu : static_cast<uint32_t>(microradians));
}

// command_handler.cpp and calibration_transaction.cpp send these.
template bool Application::send<proto::Ack>(const proto::Ack&, uint64_t, size_t);
template bool Application::send<proto::Nack>(const proto::Nack&, uint64_t, size_t);
template bool Application::send<proto::Pong>(const proto::Pong&, uint64_t, size_t);
template bool Application::send<proto::CalibrationProgress>(const proto::CalibrationProgress&, uint64_t, size_t);
template bool Application::send<proto::CalibrationResult>(const proto::CalibrationResult&, uint64_t, size_t);

}  // namespace rams::app
