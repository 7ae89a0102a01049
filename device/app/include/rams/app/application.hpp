// The device application, identical on the target (STM32F411, QEMU) and the host simulated device:
// boot self-test, the 1 kHz sample step (sensors -> calibration -> frame B -> angle engine), output
// decimation, raw streaming, calibration progress and results, every protocol command with ack/nack,
// settings persistence, faults. No heap, no I/O other than the interfaces it is given. The sample step and
// output are in application.cpp, the commands in command_handler.cpp, the calibration's answers in
// calibration_transaction.cpp.
#pragma once
#include <cstddef>
#include <cstdint>

#include "rams/app/platform.hpp"
#include "rams/app/rate_limited_fault.hpp"
#include "rams/app/sample_scheduler.hpp"
#include "rams/app/sensor_front_end.hpp"
#include "rams/app/settings.hpp"
#include "rams/app/settings_store.hpp"
#include "rams/core/angle_engine.hpp"
#include "rams/proto/frame_codec.hpp"

namespace rams::app {

struct DeviceIdentity {
  const char* serial_number = "RAMS-0000";  // ASCII, at most 16 characters are sent
  const char* firmware_version = "0.1.0";   // ASCII semantic version
};

// Instruction (QEMU) or timer-tick cost of the algorithm per sample (correction + angle engine).
struct AlgorithmCost {
  uint32_t samples = 0;
  uint32_t last = 0;
  uint32_t max = 0;
  uint64_t total = 0;
  uint32_t mean() const { return samples ? static_cast<uint32_t>(total / samples) : 0; }
};

// Measurement output queued on the link since boot (frames dropped for want of space not included).
struct OutputCounts {
  uint32_t measurement_frames = 0;
  uint32_t measurement_samples = 0;
};

class Application {
 public:
  static constexpr float kSampleRateHz = 1000;
  static constexpr uint32_t kSamplePeriodUs = 1000;
  // Headroom kept free in the transmit buffer for acks, results and faults: measurements yield first.
  static constexpr size_t kControlReserve = 2 * proto::kMaxFrameSize;

  using CycleCounter = uint32_t (*)();
  Application(Platform& platform, ByteLink& link, drivers::SpiBus& bus, SettingsFlash& flash,
              const DeviceIdentity& identity, CycleCounter cycle_counter = nullptr);

  // Loads settings, runs the sensor self-test, reports faults and says hello.
  void boot();
  // One 1 kHz sample step at device time now_us (timer-paced boards: both data-ready lines presumed alive).
  void sample(uint64_t now_us);
  // One sample the SampleScheduler decided on: at its time, with its data-ready lines' state (a dead
  // line is a lost sensor: fault accel_lost/gyro_lost with detail SensorStatus::no_data_ready).
  void sample(const SampleTiming& timing);
  // Reads and executes commands from the link (bounded work per call).
  void poll();
  // The host (re)opened the link (USB DTR raised, TCP client accepted): says hello again.
  void onLinkConnected() { sendHello(); }

  bool rebootRequested() const { return reboot_requested_; }
  const Settings& settings() const { return settings_; }
  const AlgorithmCost& algorithmCost() const { return cost_; }
  const core::AngleOutput<float>& lastOutput() const { return last_output_; }
  uint32_t droppedFrames() const { return dropped_frames_; }
  // 1 kHz ticks that never reached sample() (CPU stalls, flash erase), since boot.
  uint32_t skippedSamples() const { return skipped_samples_; }
  const OutputCounts& outputCounts() const { return output_counts_; }
  const proto::DecoderStats& decoderStats() const { return decoder_.stats(); }

 private:
  template <class Message>
  bool send(const Message& message, uint64_t time_us, size_t reserve = 0);
  void sendHello();
  void sendFault(proto::FaultCode code, bool active, uint32_t count, uint32_t detail);
  // command_handler.cpp
  void handleFrame(const proto::DecodedFrame& frame);
  void ack(const proto::DecodedFrame& frame);
  void nack(const proto::DecodedFrame& frame, proto::ResultCode result);
  void ping(const proto::DecodedFrame& frame);
  void startCalibration(const proto::DecodedFrame& frame);
  void cancelCalibration(const proto::DecodedFrame& frame);
  void setZero(const proto::DecodedFrame& frame);
  void setAxis(const proto::DecodedFrame& frame);
  void setConfig(const proto::DecodedFrame& frame);
  // The settings a set_config asks for, in `updated`: ok, or why not (engine_changed: thresholds changed).
  proto::ResultCode configured(const proto::SetConfig& command, Settings& updated, bool& engine_changed) const;
  void rebootSoon(const proto::DecodedFrame& frame);
  void applySettings(uint8_t positions_needed = 0);
  void resetEngine(const core::AngleEngineParams<float>& params);
  bool persist();
  void reportSensorHealth();
  void countSkippedTicks();
  void saveZeroWhenFinal();
  void rebaseEngineTime();
  void reportCalibration();
  void sendCalibrationResult(proto::CalibrationState state, proto::ZeroAction zero_action);
  void expireProposal();
  void reportSteps();
  void acceptCalibration(const proto::DecodedFrame& frame);
  void discardProposal(proto::CalibrationState state);
  void addMeasurement(const core::AngleOutput<float>& output);
  void addRaw(const CorrectedSample& sample);
  void sendMeasurementBatch();
  void sendRawBatch();
  uint32_t decimation() const;
  uint8_t batchSize() const;

  Platform& platform_;
  ByteLink& link_;
  SettingsStore store_;
  SensorFrontEnd sensors_;
  DeviceIdentity identity_;
  CycleCounter cycle_counter_;
  Settings settings_{};
  core::AngleEngine<float> engine_;
  core::AngleOutput<float> last_output_{};
  proto::FrameDecoder decoder_;
  uint16_t sequence_ = 0;
  uint64_t now_us_ = 0;
  uint64_t boot_us_ = 0;
  bool have_time_origin_ = false;
  uint64_t time_origin_us_ = 0;

  proto::Measurement measurement_{};
  uint64_t measurement_time_us_ = 0;
  uint32_t decimation_counter_ = 0;
  proto::RawImu raw_{};
  uint64_t raw_time_us_ = 0;

  bool calibration_active_ = false;
  uint64_t proposal_since_us_ = 0;        // when the pending proposal was made (it expires after kProposalTimeoutUs)
  RateLimitedFault step_fault_{true};  // angle_step: the first at once
  proto::ZeroSource pending_zero_source_ = proto::ZeroSource::unknown;  // of the set_zero being captured
  proto::CalibrationProgress last_progress_{};
  uint64_t last_progress_us_ = 0;

  SensorHealth reported_accel_ = SensorHealth::ok, reported_gyro_ = SensorHealth::ok;
  uint32_t dropped_frames_ = 0;
  RateLimitedFault overrun_fault_{false};  // output_overrun: dropped_frames_
  uint32_t settings_write_failures_ = 0;  // fault settings_write_failed: failed writes since boot
  bool have_last_sample_ = false;
  uint64_t last_sample_us_ = 0;
  uint32_t skipped_samples_ = 0;
  RateLimitedFault skip_fault_{false};  // sample_overrun: skipped_samples_
  bool zero_save_pending_ = false;  // set_zero accepted: persist ā₀ once the engine's zero is final
  bool reboot_pending_ = false, reboot_requested_ = false;
  uint64_t reboot_at_us_ = 0;
  AlgorithmCost cost_{};
  OutputCounts output_counts_{};
};

}  // namespace rams::app
