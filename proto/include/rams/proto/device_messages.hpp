// Messages of the binary device protocol (USB CDC / UART), one plain struct per message type.
// Wire layout and versioning rules: proto/README.md section 1. Every field is written little-endian in the
// order declared here; floats are IEEE-754 binary32 in SI units, and must be finite on the wire (JSON downstream
// cannot carry NaN/Inf). Host and firmware share these structs: no heap, no exceptions, fixed-size arrays only.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

namespace rams::proto {

// Version written in every frame header. A newer version may only add message types and append fields
// at the end of a payload (or of an array element, see sample_size); older decoders ignore the tail.
inline constexpr uint8_t kProtocolVersion = 1;
// Frames whose version byte is below this are rejected (0 is never a valid version).
inline constexpr uint8_t kMinProtocolVersion = 1;

// Numeric values are part of the wire format. Bit 0x40 set = command (host -> device).
enum class MessageType : uint8_t {
  // device -> host
  hello = 0x01,
  measurement = 0x02,
  raw_imu = 0x03,
  calibration_progress = 0x04,
  calibration_result = 0x05,
  ack = 0x06,
  nack = 0x07,
  fault = 0x08,
  pong = 0x09,
  // host -> device
  start_calibration = 0x41,
  cancel_calibration = 0x42,
  set_zero = 0x43,
  set_axis = 0x44,
  set_config = 0x45,
  get_info = 0x46,
  reboot = 0x47,
  ping = 0x48,
  accept_calibration = 0x49,
  discard_calibration = 0x4A,
};

// true for the types this version knows.
bool isKnownMessageType(uint8_t type);
// "hello", "measurement", ...; "unknown" for other values.
const char* messageTypeName(MessageType type);
inline constexpr bool isCommand(MessageType type) { return (static_cast<uint8_t>(type) & 0x40u) != 0; }

// Reason a calibration was rejected. Values mirror rams::core::CalibrationRejection one to one (same order,
// same numbers); codes from a newer device that this version does not name are passed through unchanged.
enum class CalibrationRejectionCode : uint8_t {
  none = 0,
  positions_too_close = 1,
  too_few_stationary_samples = 2,
  axis_too_steep = 3,
  inconsistent_positions = 4,
  gyro_disagrees = 5,
  cancelled = 6,
  too_few_positions = 7,
  not_finished = 8,
};
const char* describe(CalibrationRejectionCode code);
// The code's name as JSON, logs and ramsctl spell it ("positions_too_close"); nullptr for a value this version
// does not name. The same holds for the codeName() overloads below. Names and sentences: code_names.hpp.
const char* codeName(CalibrationRejectionCode code);

// Result of a command, carried by ack (always ok) and nack (anything else).
enum class ResultCode : uint8_t {
  ok = 0,
  unknown_command = 1,    // the device does not know the command's message type
  malformed = 2,          // payload too short or a field out of range
  invalid_argument = 3,   // well formed but not acceptable (e.g. axis not a unit vector)
  busy = 4,               // e.g. start_calibration while calibrating
  not_calibrated = 5,     // needs an axis first (e.g. set_zero without axis)
  storage_error = 6,      // settings could not be persisted
  not_supported = 7,      // known command, feature absent on this device
  needs_confirmation = 8, // accept_calibration of a weak result without accept_flags::accept_weak
  no_proposal = 9,        // accept/discard_calibration with no calibration result waiting for an answer
};
const char* describe(ResultCode code);
const char* codeName(ResultCode code);

enum class FaultCode : uint8_t {
  accel_lost = 1,         // ADXL355 stopped answering or wrong chip ID
  gyro_lost = 2,          // BMI088 gyro stopped answering or wrong chip ID
  sample_overrun = 3,     // sensor FIFO / sample queue overflowed; count = samples lost
  output_overrun = 4,     // transmit queue full; count = frames dropped
  watchdog_reset = 5,     // the last reset was caused by the independent watchdog
  brownout_reset = 6,     // the last reset was caused by a supply brown-out
  settings_corrupt = 7,   // both settings slots failed their CRC; defaults in use
  sensor_saturated = 8,   // a sensor hit its full-scale range
  clock_fault = 9,        // sample timing outside tolerance
  angle_step = 10,        // event: the reading jumped by more than 5 sigma in one sample while stationary;
                          //   count = steps since boot, detail = size of the last step in microradians
  settings_write_failed = 11,  // settings could not be written (flash); the new value is in use until the next
                               //   reset; count = failed writes since boot, detail = settings_write::what
};
// Fault settings_write_failed: what was being stored.
namespace settings_write {
inline constexpr uint32_t zero = 1;  // the zero reference taken at a stop (set_zero)
}  // namespace settings_write
const char* describe(FaultCode code);
const char* codeName(FaultCode code);

// Who set the stored zero (hello.zero_source), and who asks for one (set_zero, accept_calibration).
enum class ZeroSource : uint8_t {
  unknown = 0,      // set before the device recorded sources, or by a host that did not say
  calibration = 1,  // the first stop of an accepted calibration (accept_flags::reset_zero, or no zero before)
  remote = 2,       // a command from the server (through the gateway)
  field_tool = 3,   // a command from ramsctl on a directly attached laptop
};
const char* zeroSourceName(ZeroSource source);  // "unknown", "calibration", "remote", "field_tool"

// Where a calibration result stands (calibration_result.state).
enum class CalibrationState : uint8_t {
  rejected = 0,   // no axis: see reason
  proposed = 1,   // an axis waits for accept_calibration / discard_calibration; the device keeps measuring
                  //   with its previous axis and zero until then
  applied = 2,    // accepted by the operator: the axis (and zero_action) is in use and stored
  discarded = 3,  // discarded by the operator, or by a new calibration: the previous axis and zero stay
  expired = 4,    // not answered within kProposalTimeoutUs: discarded
};
const char* calibrationStateName(CalibrationState state);
// A proposal nobody answers is discarded after this long (a lost link, a closed laptop).
inline constexpr uint64_t kProposalTimeoutUs = 300'000'000;

// What accepting a calibration does to the zero (calibration_result.zero_action).
enum class ZeroAction : uint8_t {
  kept = 0,                   // the existing zero stays: readings at a position do not change
  set_at_first_position = 1,  // θ = 0 at the first calibration stop (no zero before, or reset_zero asked)
};
const char* zeroActionName(ZeroAction action);

// CalibrationResult::warnings bits (mirror rams::core::CalibrationWarning one to one, see test_core_mirror).
namespace calibration_warnings {
inline constexpr uint16_t axis_steep = 1u << 0;
inline constexpr uint16_t gyro_axis_used = 1u << 1;
inline constexpr uint16_t centre_poor = 1u << 2;
inline constexpr uint16_t gyro_unchecked = 1u << 3;
inline constexpr uint16_t positions_merged = 1u << 4;
inline constexpr uint16_t spread_small = 1u << 5;
inline constexpr uint16_t axis_uncertain = 1u << 6;
inline constexpr int kCount = 7;
// A result with any of these needs an explicit "accept anyway" (accept_flags::accept_weak).
inline constexpr uint16_t weak = axis_steep | gyro_axis_used | positions_merged | spread_small | axis_uncertain;
}  // namespace calibration_warnings
inline constexpr bool isWeakCalibration(uint16_t warnings) { return (warnings & calibration_warnings::weak) != 0; }
// Name ("spread_small") and plain-word advice of one warning bit; nullptr for bits this version does not know.
const char* calibrationWarningName(uint16_t bit);
const char* describeCalibrationWarning(uint16_t bit);

// A fixed-length ASCII text field: printable characters (0x20..0x7E), NUL padded on the right.
inline constexpr size_t kTextFieldSize = 16;
using TextField = std::array<char, kTextFieldSize>;

// ---------------------------------------------------------------------------------------------------------
// device -> host

// Sent after boot, after reconnect and in answer to get_info.
struct Hello {
  static constexpr MessageType kType = MessageType::hello;
  TextField serial_number{};             // ASCII, e.g. "RAMS-000123"
  TextField firmware_version{};          // ASCII semantic version, e.g. "0.1.0"
  uint8_t accel_chip_id = 0;             // ADXL355 PARTID register (0xED expected)
  uint8_t gyro_chip_id = 0;              // BMI088 GYRO_CHIP_ID register (0x0F expected)
  uint8_t flags = 0;                     // hello_flags bits
  float sample_rate_hz = 0;              // Hz, IMU sample rate the estimator runs at
  float output_rate_hz = 0;              // Hz, measurement output rate after decimation
  std::array<float, 3> axis{};           // unit vector in B (dimensionless), stored hinge axis v
  std::array<float, 3> centre{};         // m/s², centre of the gravity circle in B (0 = paper model)
  std::array<float, 3> zero_reference{}; // m/s², mean accelerometer reading ā0 at the zero position, in B
  // appended
  ZeroSource zero_source = ZeroSource::unknown;  // who set the stored zero (meaningful with zero_valid)
  bool operator==(const Hello&) const = default;
};
namespace hello_flags {
inline constexpr uint8_t axis_valid = 1u << 0;
inline constexpr uint8_t zero_valid = 1u << 1;
inline constexpr uint8_t raw_streaming = 1u << 2;
inline constexpr uint8_t inverted = 1u << 3;          // the operator flipped the positive direction (θ = −θ)
inline constexpr uint8_t proposal_pending = 1u << 4;  // a calibration result waits for accept/discard
inline constexpr uint8_t calibrating = 1u << 5;       // a calibration is capturing positions
}  // namespace hello_flags

// One angle estimate (rams::core::AngleOutput, in float).
struct MeasurementSample {
  uint32_t time_offset_us = 0;   // µs after the frame header's device_time_us
  float angle_rad = 0;           // rad, theta wrapped to (-pi, pi]
  float sigma_rad = 0;           // rad, 1-sigma of angle_rad
  float bias_radps = 0;          // rad/s, gyro bias component along v
  uint16_t status = 0;           // rams::core AngleStatus bits, passed through unchanged
  uint8_t flags = 0;             // bit 0 stationary (ZVD)
  bool operator==(const MeasurementSample&) const = default;
};
inline constexpr uint8_t kMeasurementStationary = 1u << 0;
inline constexpr size_t kMaxMeasurementSamples = 8;

struct Measurement {
  static constexpr MessageType kType = MessageType::measurement;
  uint8_t count = 0;                                             // samples used, 1..kMaxMeasurementSamples
  std::array<MeasurementSample, kMaxMeasurementSamples> samples{};
  bool operator==(const Measurement&) const = default;
};

// One full-rate IMU sample in frame B, for recording and replay.
struct RawImuSample {
  uint32_t time_offset_us = 0;   // µs after the frame header's device_time_us
  std::array<float, 3> accel{};  // m/s², specific force
  std::array<float, 3> gyro{};   // rad/s
  bool operator==(const RawImuSample&) const = default;
};
inline constexpr size_t kMaxRawImuSamples = 8;

struct RawImu {
  static constexpr MessageType kType = MessageType::raw_imu;
  uint8_t count = 0;                                          // samples used, 1..kMaxRawImuSamples
  std::array<RawImuSample, kMaxRawImuSamples> samples{};
  bool operator==(const RawImu&) const = default;
};

struct CalibrationProgress {
  static constexpr MessageType kType = MessageType::calibration_progress;
  uint8_t positions_captured = 0;  // stationary positions captured so far
  uint8_t positions_needed = 0;    // positions needed for a result (>= 3)
  uint8_t flags = 0;               // bit 0 stationary now, bit 1 calibration active
  bool operator==(const CalibrationProgress&) const = default;
};
namespace progress_flags {
inline constexpr uint8_t stationary = 1u << 0;
inline constexpr uint8_t active = 1u << 1;
}  // namespace progress_flags

struct CalibrationResult {
  static constexpr MessageType kType = MessageType::calibration_result;
  uint8_t accepted = 0;                            // 1 the fit gave an axis (state proposed or applied), 0 not
  CalibrationRejectionCode reason = CalibrationRejectionCode::none;  // none when accepted
  uint8_t positions_used = 0;                      // stationary positions in the fit
  uint16_t warnings = 0;                           // rams::core CalibrationWarning bits, passed through
  std::array<float, 3> axis{};                     // unit vector in B, estimated hinge axis v
  std::array<float, 3> centre{};                   // m/s², centre of the gravity circle in B
  float plane_residual_mps2 = 0;                   // m/s², RMS distance of the position means from the plane
  float spread_rad = 0;                            // rad, largest rotation between captured positions about v
  float elevation_rad = 0;                         // rad, angle of v above the horizontal
  float gyro_axis_angle_rad = -1;                  // rad, angle between gyro axis and v; negative = not available
  float axis_sigma_rad = 0;                        // rad, predicted 1-sigma direction error of v
  // appended
  CalibrationState state = CalibrationState::rejected;
  ZeroAction zero_action = ZeroAction::kept;       // proposed: what accepting without reset_zero does; applied: done
  bool operator==(const CalibrationResult&) const = default;
};

// The device accepted a command. Sent when the command is accepted, before long work (calibration) ends.
struct Ack {
  static constexpr MessageType kType = MessageType::ack;
  uint16_t command_sequence = 0;                   // sequence number from the command's frame header
  MessageType command_type = MessageType::ping;    // type of the command acknowledged
  ResultCode result = ResultCode::ok;              // always ok
  bool operator==(const Ack&) const = default;
};

// The device refused a command.
struct Nack {
  static constexpr MessageType kType = MessageType::nack;
  uint16_t command_sequence = 0;                   // sequence number from the command's frame header
  MessageType command_type = MessageType::ping;    // type of the command refused (may be unknown to us)
  ResultCode result = ResultCode::malformed;       // why; never ok
  bool operator==(const Nack&) const = default;
};

struct Fault {
  static constexpr MessageType kType = MessageType::fault;
  FaultCode code = FaultCode::sample_overrun;
  uint8_t active = 1;         // 1 fault raised (or an event, e.g. a reset), 0 fault cleared
  uint32_t count = 0;         // occurrences since boot, or items lost (samples, frames), see FaultCode
  uint32_t detail = 0;        // code-specific: e.g. the chip ID read, the reset cause register
  bool operator==(const Fault&) const = default;
};

struct Pong {
  static constexpr MessageType kType = MessageType::pong;
  uint32_t nonce = 0;         // copied from the ping
  bool operator==(const Pong&) const = default;
};

// ---------------------------------------------------------------------------------------------------------
// host -> device. Each command is answered with ack or nack quoting the command frame's sequence number.

struct StartCalibration {
  static constexpr MessageType kType = MessageType::start_calibration;
  uint8_t positions_needed = 0;   // stationary positions to capture (>= 3), 0 = device default
  bool operator==(const StartCalibration&) const = default;
};

struct CancelCalibration {
  static constexpr MessageType kType = MessageType::cancel_calibration;
  bool operator==(const CancelCalibration&) const = default;
};

// Tare: theta := 0 at the current (next stationary) position.
struct SetZero {
  static constexpr MessageType kType = MessageType::set_zero;
  // appended (an empty payload is the v1 form: source unknown)
  ZeroSource source = ZeroSource::unknown;  // remote or field_tool, stored with the zero
  bool operator==(const SetZero&) const = default;
};

struct SetAxis {
  static constexpr MessageType kType = MessageType::set_axis;
  std::array<float, 3> axis{};    // unit vector in B (|axis| = 1 within 1e-3, else nack invalid_argument)
  std::array<float, 3> centre{};  // m/s², centre of the gravity circle in B (0 = paper model)
  // appended
  uint8_t invert = 0;             // 1 = positive θ is the other way round about `axis` (stored, in hello flags)
  bool operator==(const SetAxis&) const = default;
};

// Answers a proposed calibration (calibration_result.state == proposed): its axis goes into use and is stored.
struct AcceptCalibration {
  static constexpr MessageType kType = MessageType::accept_calibration;
  uint8_t flags = 0;                        // accept_flags bits
  ZeroSource source = ZeroSource::remote;   // who accepts (stored as the zero's source with reset_zero)
  bool operator==(const AcceptCalibration&) const = default;
};
namespace accept_flags {
inline constexpr uint8_t accept_weak = 1u << 0;  // accept a weak result (isWeakCalibration) anyway
inline constexpr uint8_t reset_zero = 1u << 1;   // θ := 0 at the first calibration stop (default: keep the zero)
}  // namespace accept_flags

// Drops a proposed calibration: the previous axis and zero stay in use.
struct DiscardCalibration {
  static constexpr MessageType kType = MessageType::discard_calibration;
  bool operator==(const DiscardCalibration&) const = default;
};

// Only the fields whose bit is set in `fields` are changed.
struct SetConfig {
  static constexpr MessageType kType = MessageType::set_config;
  uint8_t fields = 0;                          // which fields apply, config_fields bits
  float output_rate_hz = 0;                    // Hz, measurement output rate (device decimates the sample rate)
  uint8_t raw_streaming = 0;                   // 1 = send raw_imu frames at the full sample rate
  float stationary_rate_threshold_radps = 0;   // rad/s, ZVD threshold on the windowed |ω - bias| (core rate_threshold)
  float stationary_accel_variance_m2ps4 = 0;   // m²/s⁴, ZVD threshold on the windowed accel covariance trace
  float min_position_separation_rad = 0;       // rad, minimum angle between calibration positions
  // appended
  uint8_t invert = 0;                          // 1 = positive θ is the other way round about the axis
  bool operator==(const SetConfig&) const = default;
};
namespace config_fields {
inline constexpr uint8_t output_rate = 1u << 0;
inline constexpr uint8_t raw_streaming = 1u << 1;
inline constexpr uint8_t stationary_rate_threshold = 1u << 2;
inline constexpr uint8_t stationary_accel_variance = 1u << 3;
inline constexpr uint8_t min_position_separation = 1u << 4;
inline constexpr uint8_t invert = 1u << 5;
}  // namespace config_fields

// Device answers with hello.
struct GetInfo {
  static constexpr MessageType kType = MessageType::get_info;
  bool operator==(const GetInfo&) const = default;
};

struct Reboot {
  static constexpr uint32_t kMagic = 0x544F4252;  // "RBOT" little-endian; anything else is malformed
  static constexpr MessageType kType = MessageType::reboot;
  uint32_t magic = kMagic;
  bool operator==(const Reboot&) const = default;
};

struct Ping {
  static constexpr MessageType kType = MessageType::ping;
  uint32_t nonce = 0;         // echoed in pong
  bool operator==(const Ping&) const = default;
};

}  // namespace rams::proto
