#include "golden_cases.hpp"

#include <cstdio>
#include <sstream>
#include <stdexcept>

namespace rams::proto::golden {
namespace {

FrameHeader header(uint16_t sequence, uint64_t device_time_us) {
  FrameHeader h;
  h.sequence = sequence;
  h.device_time_us = device_time_us;
  return h;
}

rams::host::Message hello() {
  Hello m;
  m.serial_number = rams::host::toTextField("RAMS-000123");
  m.firmware_version = rams::host::toTextField("0.1.0");
  m.accel_chip_id = 0xED;
  m.gyro_chip_id = 0x0F;
  m.flags = hello_flags::axis_valid | hello_flags::zero_valid;
  m.sample_rate_hz = 1000.0f;
  m.output_rate_hz = 100.0f;
  m.axis = {0.6f, 0.8f, 0.0f};
  m.centre = {0.01f, -0.02f, 0.03f};
  m.zero_reference = {0.0f, 0.0f, 9.80665f};
  m.zero_source = ZeroSource::remote;
  return m;
}

rams::host::Message measurement() {
  rams::host::Measurement m;
  m.samples.push_back({0, 0.5f, 0.0001f, -0.0002f, 0x0003, kMeasurementStationary});
  m.samples.push_back({10000, -3.1f, 0.00015f, 0.0001f, 0x0013, 0});
  return m;
}

rams::host::Message rawImu() {
  rams::host::RawImu m;
  m.samples.push_back({0, {0.1f, -0.2f, 9.81f}, {0.001f, -0.002f, 0.5f}});
  m.samples.push_back({1000, {0.11f, -0.21f, 9.8f}, {0.0f, 0.0f, -0.5f}});
  return m;
}

rams::host::Message calibrationResult() {
  CalibrationResult m;
  m.accepted = 1;
  m.reason = CalibrationRejectionCode::none;
  m.positions_used = 3;
  m.warnings = 0x0001;
  m.axis = {0.0f, 0.70710677f, 0.70710677f};
  m.centre = {0.002f, 0.0f, -0.001f};
  m.plane_residual_mps2 = 0.0005f;
  m.spread_rad = 0.7853982f;
  m.elevation_rad = 0.7853982f;
  m.gyro_axis_angle_rad = 0.01f;
  m.axis_sigma_rad = 0.0002f;
  m.state = CalibrationState::proposed;
  m.zero_action = ZeroAction::kept;
  return m;
}

rams::host::Message calibrationRejected() {
  CalibrationResult m;
  m.accepted = 0;
  m.reason = CalibrationRejectionCode::positions_too_close;
  m.positions_used = 3;
  m.axis = {1.0f, 0.0f, 0.0f};
  m.spread_rad = 0.05f;
  m.gyro_axis_angle_rad = -1.0f;
  return m;
}

rams::host::Message setConfig() {
  SetConfig m;
  m.fields = config_fields::output_rate | config_fields::raw_streaming | config_fields::stationary_rate_threshold;
  m.output_rate_hz = 50.0f;
  m.raw_streaming = 1;
  m.stationary_rate_threshold_radps = 0.0087266f;
  return m;
}

rams::host::Message setConfigInvert() {
  SetConfig m;
  m.fields = config_fields::invert;
  m.invert = 1;
  return m;
}

std::vector<GoldenCase> makeCases() {
  const std::string h = "header: version=1 sequence=";
  return {
      {"hello", header(1, 1500000), hello(),
       "hello: serial_number=\"RAMS-000123\" firmware_version=\"0.1.0\" accel_chip_id=0xED gyro_chip_id=0x0F\n"
       "flags=0x03 (axis_valid, zero_valid) sample_rate_hz=1000 output_rate_hz=100\n"
       "axis=[0.6, 0.8, 0] centre=[0.01, -0.02, 0.03] m/s^2 zero_reference=[0, 0, 9.80665] m/s^2\n"
       "zero_source=2 (remote)\n"
       "header: sequence=1 device_time_us=1500000"},
      {"measurement", header(42, 1234567890), measurement(),
       "measurement: count=2 sample_size=19\n"
       "[0] time_offset_us=0 angle_rad=0.5 sigma_rad=0.0001 bias_radps=-0.0002 status=0x0003 flags=0x01 (stationary)\n"
       "[1] time_offset_us=10000 angle_rad=-3.1 sigma_rad=0.00015 bias_radps=0.0001 status=0x0013 flags=0x00\n"
       "header: sequence=42 device_time_us=1234567890"},
      {"raw_imu", header(43, 1234568000), rawImu(),
       "raw_imu: count=2 sample_size=28\n"
       "[0] time_offset_us=0 accel=[0.1, -0.2, 9.81] m/s^2 gyro=[0.001, -0.002, 0.5] rad/s\n"
       "[1] time_offset_us=1000 accel=[0.11, -0.21, 9.8] m/s^2 gyro=[0, 0, -0.5] rad/s\n"
       "header: sequence=43 device_time_us=1234568000"},
      {"calibration_progress", header(7, 5000000), CalibrationProgress{2, 3, progress_flags::stationary |
                                                                               progress_flags::active},
       "calibration_progress: positions_captured=2 positions_needed=3 flags=0x03 (stationary, active)\n"
       "header: sequence=7 device_time_us=5000000"},
      {"calibration_result", header(8, 6000000), calibrationResult(),
       "calibration_result: accepted=1 reason=0 (none) positions_used=3 warnings=0x0001 (axis_steep)\n"
       "axis=[0, 0.70710677, 0.70710677] centre=[0.002, 0, -0.001] m/s^2 plane_residual_mps2=0.0005\n"
       "spread_rad=0.7853982 elevation_rad=0.7853982 gyro_axis_angle_rad=0.01 axis_sigma_rad=0.0002\n"
       "state=1 (proposed) zero_action=0 (kept)\n"
       "header: sequence=8 device_time_us=6000000"},
      {"calibration_result_rejected", header(9, 6100000), calibrationRejected(),
       "calibration_result: accepted=0 reason=1 (positions_too_close) positions_used=3 warnings=0\n"
       "axis=[1, 0, 0] centre=[0, 0, 0] plane_residual_mps2=0 spread_rad=0.05 elevation_rad=0\n"
       "gyro_axis_angle_rad=-1 (not available) axis_sigma_rad=0 state=0 (rejected) zero_action=0 (kept)\n"
       "header: sequence=9 device_time_us=6100000"},
      {"ack", header(10, 6200000), Ack{513, MessageType::set_zero, ResultCode::ok},
       "ack: command_sequence=513 command_type=0x43 (set_zero) result=0 (ok)\n"
       "header: sequence=10 device_time_us=6200000"},
      {"nack", header(11, 6300000), Nack{514, MessageType::start_calibration, ResultCode::busy},
       "nack: command_sequence=514 command_type=0x41 (start_calibration) result=4 (busy)\n"
       "header: sequence=11 device_time_us=6300000"},
      {"fault", header(12, 6400000), Fault{FaultCode::sample_overrun, 1, 17, 0},
       "fault: code=3 (sample_overrun) active=1 count=17 detail=0\n"
       "header: sequence=12 device_time_us=6400000"},
      {"pong", header(13, 6500000), Pong{0xDEADBEEF},
       "pong: nonce=0xDEADBEEF\nheader: sequence=13 device_time_us=6500000"},
      {"start_calibration", header(513, 0), StartCalibration{3},
       "start_calibration: positions_needed=3\nheader: sequence=513 device_time_us=0"},
      {"cancel_calibration", header(514, 0), CancelCalibration{},
       "cancel_calibration: (empty payload)\nheader: sequence=514 device_time_us=0"},
      {"set_zero", header(515, 0), SetZero{ZeroSource::field_tool},
       "set_zero: source=3 (field_tool)\nheader: sequence=515 device_time_us=0"},
      {"set_axis", header(516, 0), SetAxis{{0.0f, 0.0f, 1.0f}, {0.0f, 0.0f, 0.0f}, 1},
       "set_axis: axis=[0, 0, 1] centre=[0, 0, 0] m/s^2 invert=1\nheader: sequence=516 device_time_us=0"},
      {"set_config", header(517, 0), setConfig(),
       "set_config: fields=0x07 (output_rate, raw_streaming, stationary_rate_threshold) output_rate_hz=50\n"
       "raw_streaming=1 stationary_rate_threshold_radps=0.0087266 stationary_accel_variance_m2ps4=0\n"
       "min_position_separation_rad=0 invert=0\nheader: sequence=517 device_time_us=0"},
      {"set_config_invert", header(520, 0), setConfigInvert(),
       "set_config: fields=0x20 (invert) output_rate_hz=0 raw_streaming=0 stationary_rate_threshold_radps=0\n"
       "stationary_accel_variance_m2ps4=0 min_position_separation_rad=0 invert=1\n"
       "header: sequence=520 device_time_us=0"},
      {"accept_calibration", header(521, 0),
       AcceptCalibration{accept_flags::accept_weak | accept_flags::reset_zero, ZeroSource::remote},
       "accept_calibration: flags=0x03 (accept_weak, reset_zero) source=2 (remote)\n"
       "header: sequence=521 device_time_us=0"},
      {"discard_calibration", header(522, 0), DiscardCalibration{},
       "discard_calibration: (empty payload)\nheader: sequence=522 device_time_us=0"},
      {"get_info", header(518, 0), GetInfo{}, "get_info: (empty payload)\nheader: sequence=518 device_time_us=0"},
      {"reboot", header(519, 0), Reboot{}, "reboot: magic=0x544F4252\nheader: sequence=519 device_time_us=0"},
      {"ping", header(65535, 0), Ping{0x01020304},
       "ping: nonce=0x01020304\nheader: sequence=65535 device_time_us=0"},
  };
}

}  // namespace

const std::vector<GoldenCase>& goldenCases() {
  static const std::vector<GoldenCase> cases = makeCases();
  return cases;
}

std::string formatHex(const std::vector<uint8_t>& bytes, const GoldenCase& golden) {
  std::string text = "# RAMS device frame (proto/README.md section 1), COBS encoded, 0x00 delimiter included.\n";
  std::istringstream fields(golden.fields);
  std::string line;
  while (std::getline(fields, line)) text += "# " + line + "\n";
  for (size_t i = 0; i < bytes.size(); ++i) {
    char byte[4];
    std::snprintf(byte, sizeof byte, "%02x", bytes[i]);
    text += byte;
    text += (i % 16 == 15 || i + 1 == bytes.size()) ? "\n" : " ";
  }
  return text;
}

std::string vectorPath(const std::string& name) { return std::string(RAMS_FRAME_VECTOR_DIR) + "/" + name + ".hex"; }

}  // namespace rams::proto::golden
