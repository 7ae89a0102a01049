// The sample step, output and fault reporting, and the command dispatch (calibration_transaction.cpp holds the
// calibration's answers). Over 400 lines because handleFrame() checks every command's arguments in one place.
#include "rams/app/application.hpp"

#include <cmath>
#include <new>

#include "rams/app/engine_settings.hpp"
#include "rams/proto/command_limits.hpp"

namespace rams::app {
namespace {
using proto::ResultCode;
namespace limits = proto::command_limits;

void copyText(proto::TextField& field, const char* text) {
  field.fill('\0');
  for (size_t i = 0; i < field.size() && text[i] != '\0'; ++i) {
    const char c = text[i];
    field[i] = (c >= 0x20 && c <= 0x7E) ? c : '?';
  }
}

bool finite(float value) { return std::isfinite(value); }

core::AxisEstimate<float> axisFromSettings(const Settings& settings) {
  core::AxisEstimate<float> axis;
  axis.v = core::Vector3<float>(settings.axis[0], settings.axis[1], settings.axis[2]);
  axis.centre = core::Vector3<float>(settings.centre[0], settings.centre[1], settings.centre[2]);
  axis.centre_estimated = axis.centre.squaredNorm() > 0;
  return axis;
}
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
  if (skipped_samples_ != reported_skipped_samples_ && now_us_ - last_skip_report_us_ >= 1000000) {
    last_skip_report_us_ = now_us_;
    reported_skipped_samples_ = skipped_samples_;
    sendFault(proto::FaultCode::sample_overrun, true, skipped_samples_, 0);
  }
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
  addMeasurement(output, now_us_);
  if (settings_.raw_streaming) addRaw(corrected, now_us_);
  if (dropped_frames_ != reported_dropped_frames_ && now_us_ - last_overrun_report_us_ >= 1000000) {
    last_overrun_report_us_ = now_us_;
    reported_dropped_frames_ = dropped_frames_;
    sendFault(proto::FaultCode::output_overrun, true, dropped_frames_, 0);
  }
}

void Application::sample(const SampleTiming& timing) {
  sensors_.setDataReady(timing.accel_alive, timing.gyro_alive);
  sample(timing.time_us);
}

void Application::addMeasurement(const core::AngleOutput<float>& output, uint64_t now_us) {
  if (++decimation_counter_ < decimation()) return;
  decimation_counter_ = 0;
  if (measurement_.count == 0) measurement_time_us_ = now_us;
  proto::MeasurementSample& sample = measurement_.samples[measurement_.count++];
  sample.time_offset_us = static_cast<uint32_t>(now_us - measurement_time_us_);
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

void Application::addRaw(const CorrectedSample& corrected, uint64_t now_us) {
  if (raw_.count == 0) raw_time_us_ = now_us;
  proto::RawImuSample& sample = raw_.samples[raw_.count++];
  sample.time_offset_us = static_cast<uint32_t>(now_us - raw_time_us_);
  for (int i = 0; i < 3; ++i) {
    sample.accel[i] = corrected.accel[i];
    sample.gyro[i] = corrected.gyro[i];
  }
  if (raw_.count >= proto::kMaxRawImuSamples) sendRawBatch();
}

// Steps are rare and each one matters: the first is reported at once, later ones at most once a second.
void Application::reportSteps() {
  const uint32_t steps = engine_.steps();
  if (steps == reported_steps_ || (reported_steps_ != 0 && now_us_ - last_step_report_us_ < 1000000)) return;
  reported_steps_ = steps;
  last_step_report_us_ = now_us_;
  const float microradians = engine_.lastStep() * 1e6f;
  sendFault(proto::FaultCode::angle_step, true, steps,
            microradians >= 4.0e9f ? 0xFFFFFFFFu : static_cast<uint32_t>(microradians));
}

void Application::poll() {
  if (reboot_pending_) return;
  uint8_t chunk[64];
  // Bounded: at most 8 chunks per call, the rest waits for the next call.
  for (int round = 0; round < 8; ++round) {
    const size_t count = link_.read(chunk, sizeof chunk);
    if (count == 0) break;
    decoder_.feed(chunk, count, [this](const proto::DecodedFrame& frame) { handleFrame(frame); });
    if (reboot_pending_) break;
  }
}

void Application::ack(const proto::DecodedFrame& frame) {
  proto::Ack message;
  message.command_sequence = frame.header.sequence;
  message.command_type = frame.header.type;
  send(message, now_us_);
}

void Application::nack(const proto::DecodedFrame& frame, ResultCode result) {
  proto::Nack message;
  message.command_sequence = frame.header.sequence;
  message.command_type = frame.header.type;
  message.result = result;
  send(message, now_us_);
}

void Application::handleFrame(const proto::DecodedFrame& frame) {
  using proto::MessageType;
  switch (frame.header.type) {
    case MessageType::ping: {
      proto::Ping ping;
      if (!proto::decodePayload(frame, ping)) return nack(frame, ResultCode::malformed);
      ack(frame);
      proto::Pong pong;
      pong.nonce = ping.nonce;
      send(pong, now_us_);
      return;
    }
    case MessageType::get_info:
      ack(frame);
      sendHello();
      return;
    case MessageType::start_calibration: {
      proto::StartCalibration command;
      if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
      if (!limits::positionsNeededValid(command.positions_needed)) return nack(frame, ResultCode::invalid_argument);
      if (engine_.calibrationProgress().active) return nack(frame, ResultCode::busy);
      if (sensors_.accelHealth() != SensorHealth::ok || sensors_.gyroHealth() != SensorHealth::ok)
        return nack(frame, ResultCode::busy);
      ack(frame);
      if (engine_.proposalPending()) discardProposal(proto::CalibrationState::discarded);
      if (command.positions_needed != 0 &&
          command.positions_needed != engine_.params().calibration.positions_needed) {
        // Other thresholds need another engine: it resumes from the stored axis and zero at the next stop.
        applySettings(command.positions_needed);
      }
      engine_.startCalibration();
      zero_save_pending_ = false;
      last_progress_ = {};
      last_progress_us_ = 0;
      return;
    }
    case MessageType::cancel_calibration:
      // Cancelling while the result waits for an answer is a discard: either way the previous axis stays.
      if (engine_.proposalPending()) {
        ack(frame);
        return discardProposal(proto::CalibrationState::discarded);
      }
      if (!engine_.calibrationProgress().active) return nack(frame, ResultCode::invalid_argument);
      ack(frame);
      engine_.cancelCalibration();
      return;
    case MessageType::accept_calibration:
      return acceptCalibration(frame);
    case MessageType::discard_calibration:
      if (!engine_.proposalPending()) return nack(frame, ResultCode::no_proposal);
      ack(frame);
      return discardProposal(proto::CalibrationState::discarded);
    case MessageType::set_zero: {
      proto::SetZero command;
      if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
      if (!settings_.axis_valid) return nack(frame, ResultCode::not_calibrated);
      ack(frame);
      engine_.setZero();
      zero_save_pending_ = true;
      pending_zero_source_ = command.source;
      return;
    }
    case MessageType::set_axis: {
      proto::SetAxis command;
      if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
      float norm_squared = 0;
      for (float component : command.axis) norm_squared += component * component;
      bool all_finite = true;
      for (int i = 0; i < 3; ++i) all_finite = all_finite && finite(command.axis[i]) && finite(command.centre[i]);
      if (!all_finite || std::fabs(std::sqrt(norm_squared) - 1.0f) > static_cast<float>(limits::kAxisUnitTolerance) ||
          !limits::flagValid(command.invert))
        return nack(frame, ResultCode::invalid_argument);
      if (engine_.calibrationProgress().active) return nack(frame, ResultCode::busy);
      const Settings previous = settings_;
      settings_.axis_valid = 1;
      settings_.axis = command.axis;
      settings_.centre = command.centre;
      settings_.invert = command.invert;
      settings_.zero_valid = 0;
      settings_.zero_source = 0;
      if (!persist()) {
        settings_ = previous;
        return nack(frame, ResultCode::storage_error);
      }
      ack(frame);
      if (engine_.proposalPending()) discardProposal(proto::CalibrationState::discarded);
      engine_.setAxis(axisFromSettings(settings_));
      zero_save_pending_ = false;
      return;
    }
    case MessageType::set_config: {
      proto::SetConfig command;
      if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
      namespace fields = proto::config_fields;
      Settings updated = settings_;
      if (command.fields & fields::output_rate) {
        // The protocol's range, and at most this device's sample rate (it decimates, never interpolates).
        if (!limits::output_rate_hz.contains(command.output_rate_hz) || command.output_rate_hz > kSampleRateHz)
          return nack(frame, ResultCode::invalid_argument);
        updated.output_rate_hz = command.output_rate_hz;
      }
      if (command.fields & fields::raw_streaming) {
        if (!limits::flagValid(command.raw_streaming)) return nack(frame, ResultCode::invalid_argument);
        updated.raw_streaming = command.raw_streaming;
      }
      if (command.fields & fields::invert) {
        if (!limits::flagValid(command.invert)) return nack(frame, ResultCode::invalid_argument);
        updated.invert = command.invert;
      }
      bool engine_changed = false;
      if (command.fields & fields::stationary_rate_threshold) {
        if (!limits::stationary_rate_threshold_radps.contains(command.stationary_rate_threshold_radps))
          return nack(frame, ResultCode::invalid_argument);
        updated.stationary_rate_threshold_radps = command.stationary_rate_threshold_radps;
        engine_changed = true;
      }
      if (command.fields & fields::stationary_accel_variance) {
        if (!limits::stationary_accel_variance_m2ps4.contains(command.stationary_accel_variance_m2ps4))
          return nack(frame, ResultCode::invalid_argument);
        updated.stationary_accel_variance_m2ps4 = command.stationary_accel_variance_m2ps4;
        engine_changed = true;
      }
      if (command.fields & fields::min_position_separation) {
        if (!limits::min_position_separation_rad.contains(command.min_position_separation_rad))
          return nack(frame, ResultCode::invalid_argument);
        updated.min_position_separation_rad = command.min_position_separation_rad;
        engine_changed = true;
      }
      if (engine_changed && engine_.calibrationProgress().active) return nack(frame, ResultCode::busy);
      const Settings previous = settings_;
      settings_ = updated;
      if (!persist()) {
        settings_ = previous;
        return nack(frame, ResultCode::storage_error);
      }
      ack(frame);
      if (engine_changed) {
        applySettings();  // new thresholds: a fresh engine with the stored axis; the zero is re-taken
      }
      decimation_counter_ = 0;
      if (command.fields & fields::invert) sendHello();
      return;
    }
    case MessageType::reboot: {
      proto::Reboot command;
      if (!proto::decodePayload(frame, command) || command.magic != proto::Reboot::kMagic)
        return nack(frame, ResultCode::malformed);
      ack(frame);
      // Give the link time to carry the ack out before the reset.
      reboot_pending_ = true;
      reboot_at_us_ = now_us_ + 200000;
      return;
    }
    default:
      // Device -> host types (or anything this firmware has no handler for).
      return nack(frame, ResultCode::unknown_command);
  }
}

// calibration_transaction.cpp sends these.
template bool Application::send<proto::CalibrationProgress>(const proto::CalibrationProgress&, uint64_t, size_t);
template bool Application::send<proto::CalibrationResult>(const proto::CalibrationResult&, uint64_t, size_t);

}  // namespace rams::app
