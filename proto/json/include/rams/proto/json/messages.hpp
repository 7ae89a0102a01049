#pragma once
// Framed JSON protocol (gateway <-> server <-> browser): one JSON object per WebSocket text message,
// always with "v" (protocol version, integer) and "type". Documented in proto/README.md section 2,
// one JSON Schema per message in proto/schema/. Units are SI and written in every field name or comment.
#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <variant>
#include <vector>

#include <nlohmann/json.hpp>

#include "rams/proto/json/command_args.hpp"

namespace rams::proto::json {

// Version this library writes, and the oldest version it still reads.
inline constexpr int kProtocolVersion = 1;
inline constexpr int kMinProtocolVersion = 1;

// Bounds on hostile input. Every receiver uses the same defaults; a message over a bound is rejected whole.
struct Limits {
  std::size_t max_message_bytes = 1 << 20;  // bytes of one WebSocket text message
  std::size_t max_samples_per_batch = 4096;  // samples in one measurement_batch / one entry of live.batches
  std::size_t max_live_batches = 256;        // entries (one per device) in one live message
  std::size_t max_id_length = 128;           // bytes of ids: gateway id, device serial, command id, names
  std::size_t max_text_length = 1024;        // bytes of human text: messages, versions, tokens
  std::size_t max_devices_per_request = 256; // entries in subscribe / unsubscribe / welcome.committed
  std::size_t max_nesting_depth = 8;         // nesting of arrays/objects (command args are the deepest part)
};

// ---------------------------------------------------------------------------------------------------------
// Enumerations (written on the wire as their lower-case names, e.g. "timed_out")

enum class ErrorCode {
  // produced by the parser
  bad_json,             // not valid JSON text
  not_object,           // the top level is not a JSON object
  too_large,            // message, string, array or nesting over a Limits bound
  missing_field,        // a required field is absent
  wrong_type,           // a field has the wrong JSON type (e.g. string instead of integer)
  out_of_range,         // a number outside its range, or not finite
  count_mismatch,       // a column's length differs from "count"
  invalid_value,        // a string not in its enumeration, or a value inconsistent with another field
  unknown_type,         // "type" names no message of this protocol
  unsupported_version,  // "v" outside [kMinProtocolVersion, kProtocolVersion]
  // produced by services
  unauthorized,         // bad or missing token, or role too low
  unknown_device,       // device serial not known to the receiver
  unknown_command,      // command id not known
  busy,                 // receiver overloaded (queue full); retry later
  not_allowed,          // message not valid in this direction or connection state (e.g. batch before hello)
  internal,             // receiver-side failure; the message may be retried
};

enum class LinkState { up, down };

enum class EventKind {
  fault,                 // device reported a fault; "code" names it (sensor_lost, overrun, watchdog_reset, ...)
  measurements_dropped,  // measurements lost for good (e.g. gateway outbox full); "count" is exact
  device_reset,          // device restarted (time went back, or a new hello arrived)
  batches_lost,          // batches acknowledged earlier that the server's database no longer holds (restored from
                         // an older backup, an asynchronous replica promoted): sent again as empty batches, so the
                         // seqs stay contiguous; "count" is the exact number of batches (> 0), the message the seqs
};

enum class CommandKind {
  calibrate, cancel_calibration, zero, set_config, reboot, set_axis,
  accept_calibration,   // apply the calibration the device proposed (args accept_weak, reset_zero)
  discard_calibration,  // drop it: the device keeps its previous axis and zero
};

// Where a calibration result stands (rams::proto::CalibrationState, same order and numbers).
enum class CalibrationState {
  rejected,   // the fit gave no axis; nothing changed on the device
  proposed,   // an axis waits for accept_calibration / discard_calibration; the device still uses the previous one
  applied,    // the proposal was accepted: the device measures about the new axis
  discarded,  // the proposal was discarded: the previous axis and zero are in use again
  expired,    // the proposal was not answered within the device's timeout and was dropped
};

// What a calibration did to the zero (rams::proto::ZeroAction, same numbers).
enum class ZeroAction {
  kept,                   // the existing zero is kept
  set_at_first_position,  // the zero is the first calibration stop
};

// Who set the device's zero, as the device remembers it (rams::proto::ZeroSource, same numbers).
enum class ZeroSource { unknown, calibration, remote, field_tool };

// Progress of a command as the gateway reports it to the server.
enum class CommandState { acknowledged, done, failed, timed_out };

// Life cycle of a command as the server reports it to browsers (superset of CommandState).
// In the order a command goes through them, to one of the three final ones (timed_out last).
enum class CommandPhase { pending, sent, acknowledged, done, failed, timed_out };
// A final phase is never left: nothing more happens to the command.
constexpr bool isFinal(CommandPhase phase) {
  return phase == CommandPhase::done || phase == CommandPhase::failed || phase == CommandPhase::timed_out;
}
// Whether a command in phase `from` may go on to phase `to`: never back, never out of a final phase.
constexpr bool mayFollow(CommandPhase from, CommandPhase to) {
  return !isFinal(from) && (isFinal(to) || static_cast<int>(from) <= static_cast<int>(to));
}

// ---------------------------------------------------------------------------------------------------------
// Shared parts

// Columnar samples: all vectors have the same length (the "count" on the wire).
struct MeasurementColumns {
  std::vector<std::int64_t> t_ns;      // sample time, UTC nanoseconds since 1970-01-01, >= 0
  std::vector<double> angle_rad;       // rotation angle theta about the hinge axis, rad, finite
  std::vector<double> sigma_rad;       // standard deviation of theta, rad, >= 0
  std::vector<std::uint8_t> stationary;// 1 when the zero-velocity detector says stationary, else 0
  std::vector<double> bias_radps;      // estimated gyro bias along the axis v, rad/s, finite
  std::vector<std::uint16_t> status;   // device status bits (rams::core AngleStatus), 0..65535

  std::size_t size() const { return t_ns.size(); }
  void reserve(std::size_t n);
  void clear();
  // Appends one sample to every column.
  void push(std::int64_t t, double angle, double sigma, bool is_stationary, double bias, std::uint16_t bits);
  bool operator==(const MeasurementColumns&) const = default;
};

// Decoder statistics of one device link (mirrors rams::proto::DecoderStats), counters since gateway start.
struct LinkStats {
  std::uint64_t frames = 0;         // valid frames decoded
  std::uint64_t crc_errors = 0;     // frames dropped for a bad CRC
  std::uint64_t oversize = 0;       // frames longer than the maximum frame size
  std::uint64_t unknown_type = 0;   // frames of a message type the gateway does not know
  std::uint64_t malformed = 0;      // frames of a known type with a bad payload
  std::uint64_t bad_version = 0;    // frames with a protocol version below the supported range
  std::uint64_t cobs_errors = 0;    // COBS blocks cut short (line noise, truncated frame)
  std::uint64_t runts = 0;          // frames shorter than header + CRC
  std::uint64_t dropped_bytes = 0;  // wire bytes of all discarded frames
  bool operator==(const LinkStats&) const = default;
};

// Quality figures of an axis estimate (see rams::core::AxisEstimate and the binary calibration_result).
struct AxisQuality {
  double plane_residual_mps2 = 0;  // RMS distance of the position means from the fitted plane, m/s², >= 0
  double spread_rad = 0;           // largest rotation between captured positions about v, rad, [0, 2pi]
  double elevation_rad = 0;        // angle of v above the horizontal plane, rad, [-pi/2, pi/2]
  double gyro_axis_angle_rad = -1; // angle between gyro axis and v, rad, [0, pi]; -1 = not available
  double axis_sigma_rad = 0;       // predicted 1-sigma direction error of v, rad, >= 0
  std::uint32_t positions_used = 0;  // stationary positions in the fit
  bool operator==(const AxisQuality&) const = default;
};

// ---------------------------------------------------------------------------------------------------------
// gateway -> server

struct GatewayHello {  // first message on a gateway connection
  std::string gateway_id;        // stable name of the gateway, 1..max_id_length bytes
  std::string token;             // per-gateway secret, 1..max_text_length bytes
  std::string software_version;  // e.g. "rams-gateway 0.1.0"
  int min_version = kMinProtocolVersion;  // oldest protocol version the gateway speaks
  int max_version = kProtocolVersion;     // newest protocol version the gateway speaks
  bool operator==(const GatewayHello&) const = default;
};

struct DeviceHello {  // a device appeared on the gateway (binary hello relayed)
  std::string device;            // device serial number
  std::string firmware_version;
  std::uint32_t accel_chip_id = 0;  // ADXL355 PARTID register (0xED = 237 expected)
  std::uint32_t gyro_chip_id = 0;   // BMI088 GYRO_CHIP_ID register (0x0F = 15 expected)
  double sample_rate_hz = 0;        // IMU sample rate the estimator runs at, Hz, >= 0
  double output_rate_hz = 0;        // measurement output rate, Hz, >= 0
  bool raw_streaming = false;       // device sends raw IMU data at the full sample rate
  std::optional<std::array<double, 3>> axis;         // stored unit hinge axis v in B (absent: not calibrated)
  std::optional<std::array<double, 3>> centre_mps2;  // stored gravity-circle centre in B, m/s² (with axis)
  std::optional<std::array<double, 3>> zero_reference_mps2;  // mean accel at the zero position in B, m/s²
                                                              // (absent: no zero set)
  std::int64_t t_ns = 0;            // UTC ns when the gateway received the hello
  bool invert = false;              // the user flipped the positive direction of the angle
  bool proposal_pending = false;    // a calibration result waits for accept / discard
  bool calibrating = false;         // a calibration is running
  ZeroSource zero_source = ZeroSource::unknown;  // who set the present zero
  bool operator==(const DeviceHello&) const = default;
};

struct MeasurementBatch {
  std::string device;
  std::uint64_t seq = 0;  // batch sequence number, per device, starts at 1, +1 per batch, never reused
  MeasurementColumns samples;
  bool operator==(const MeasurementBatch&) const = default;
};

struct DeviceStatus {
  std::string device;
  LinkState link = LinkState::down;
  LinkStats stats;
  std::int64_t t_ns = 0;  // UTC ns of this report
  bool operator==(const DeviceStatus&) const = default;
};

struct CalibrationProgress {  // gateway -> server, and server -> browser (same message)
  std::string device;
  std::string command_id;        // command that started the calibration ("" if started locally)
  std::uint32_t positions_captured = 0;
  std::uint32_t positions_needed = 0;  // >= 1
  bool stationary = false;       // device is stationary right now
  bool active = false;           // calibration still running
  std::int64_t t_ns = 0;
  bool operator==(const CalibrationProgress&) const = default;
};

struct CalibrationResult {  // gateway -> server, and server -> browser (same message)
  std::string device;
  std::string command_id;
  bool accepted = false;
  std::string reason;             // rams::proto::CalibrationRejectionCode name: "none", "positions_too_close", ...
  std::uint32_t warnings = 0;     // rams::core::CalibrationWarning bits, 0..65535
  std::array<double, 3> axis{};   // unit hinge axis v in B (meaningful when accepted)
  std::array<double, 3> centre_mps2{};  // centre of the gravity circle in B, m/s²
  AxisQuality quality;
  std::int64_t t_ns = 0;
  // Absent on the wire (an older gateway): applied when accepted, else rejected.
  CalibrationState state = CalibrationState::rejected;
  bool weak = false;                      // the result needs an explicit "accept anyway"
  std::vector<std::string> weak_reasons;  // names of the warning bits that make it weak (non-empty exactly when weak)
  std::vector<std::string> advice;        // one plain-word sentence per warning bit set, for the operator
  ZeroAction zero_action = ZeroAction::kept;
  bool operator==(const CalibrationResult&) const = default;
};

struct Event {
  std::string device;
  EventKind kind = EventKind::fault;
  std::string code;         // fault: rams::proto::FaultCode name (e.g. "gyro_lost"); else "" or a sub-reason
  bool active = true;       // fault raised (true) or cleared (false); true for other kinds
  std::uint64_t count = 0;  // measurements_dropped: exact number lost (> 0); batches_lost: exact number of
                            // batches (> 0); fault: device's count; else 0
  std::string message;      // human explanation
  std::int64_t t_ns = 0;
  bool operator==(const Event&) const = default;
};

struct CommandResult {
  std::string id;       // command id from the server's command
  std::string device;
  CommandState state = CommandState::acknowledged;
  std::string code;     // "ok", a rams::proto::ResultCode name from the device's nack ("busy", "invalid_argument",
                        // ...), or a gateway reason ("no_response", "device_offline")
  std::string message;  // human explanation
  bool operator==(const CommandResult&) const = default;
};

// ---------------------------------------------------------------------------------------------------------
// server -> gateway

struct CommittedSeq {
  std::string device;
  std::uint64_t seq = 0;  // every batch of this device with seq <= this is committed
  bool operator==(const CommittedSeq&) const = default;
};

struct Welcome {  // answer to gateway_hello
  int version = kProtocolVersion;  // protocol version chosen for this connection
  int min_version = kMinProtocolVersion;
  int max_version = kProtocolVersion;
  std::int64_t server_time_ns = 0;     // server UTC ns
  std::vector<CommittedSeq> committed; // last committed seq per device known for this gateway
  bool operator==(const Welcome&) const = default;
};

struct Ack {  // cumulative acknowledgement: gateway may delete every batch of device with seq <= this
  std::string device;
  std::uint64_t seq = 0;
  bool operator==(const Ack&) const = default;
};

struct Command {
  std::string id;      // unique command id (server-assigned)
  std::string device;
  CommandKind kind = CommandKind::zero;
  nlohmann::json args = nlohmann::json::object();  // kind-specific arguments (README §2), always an object
  std::uint32_t timeout_ms = 0;  // the gateway reports timed_out if the device has not answered by then, > 0
  // `args` read for `kind` (parseCommandArgs); filled by the parser, not written by the serializer (which writes
  // `args`): a receiver acts on this, never on the JSON.
  CommandArgs arguments{};
  // arguments follows from kind and args, so it is not compared.
  bool operator==(const Command& other) const {
    return id == other.id && device == other.device && kind == other.kind && args == other.args &&
           timeout_ms == other.timeout_ms;
  }
};
static_assert(std::variant_size_v<CommandArgs> == static_cast<std::size_t>(CommandKind::discard_calibration) + 1,
              "one CommandArgs alternative per CommandKind, in the enum's order");
inline CommandKind kindOf(const CommandArgs& arguments) { return static_cast<CommandKind>(arguments.index()); }

// Sent by any side (also server -> browser). "ref" names what it refers to (a message type, command id
// or batch seq as text), empty if nothing. min/max_version are set for unsupported_version.
struct Error {
  ErrorCode code = ErrorCode::internal;
  std::string message;  // human message naming the bad field
  std::string field;    // JSON path of the bad field, e.g. "angle_rad[3]"; "" if none
  std::string ref;
  int min_version = kMinProtocolVersion;
  int max_version = kProtocolVersion;
  bool operator==(const Error&) const = default;
};

// ---------------------------------------------------------------------------------------------------------
// browser <-> server

struct Subscribe {  // browser -> server; "*" subscribes to every device
  std::vector<std::string> devices;
  double max_rate_hz = 0;  // desired live sample rate per device, Hz; 0 = server default
  bool operator==(const Subscribe&) const = default;
};

struct Unsubscribe {  // browser -> server; "*" unsubscribes from every device
  std::vector<std::string> devices;
  bool operator==(const Unsubscribe&) const = default;
};

struct LiveBatch {  // one device's decimated measurements in a live message
  std::string device;
  std::uint32_t decimation = 1;  // source samples represented by each live sample, >= 1
  MeasurementColumns samples;
  bool operator==(const LiveBatch&) const = default;
};

struct Live {  // server -> browser: the new live samples of every subscribed device since the last live message
  std::vector<LiveBatch> batches;  // at most one per device, at most Limits::max_live_batches
  bool operator==(const Live&) const = default;
};

struct DeviceUpdate {  // server -> browser: device status changed
  std::string device;
  std::string name;        // human name, e.g. "left elevator"
  std::string gateway_id;  // gateway holding the device ("" if none)
  LinkState link = LinkState::down;
  std::int64_t last_seen_ns = 0;  // UTC ns of the last data from the device, 0 if never
  std::string firmware_version;
  std::optional<std::array<double, 3>> axis;  // current hinge axis v in B (absent: not calibrated)
  bool operator==(const DeviceUpdate&) const = default;
};

struct CommandUpdate {  // server -> browser: command life cycle
  std::string id;
  std::string device;
  CommandKind kind = CommandKind::zero;
  CommandPhase phase = CommandPhase::pending;
  std::string code;
  std::string message;
  std::int64_t t_ns = 0;
  bool operator==(const CommandUpdate&) const = default;
};

using Message = std::variant<GatewayHello, DeviceHello, MeasurementBatch, DeviceStatus, CalibrationProgress,
                             CalibrationResult, Event, CommandResult, Welcome, Ack, Command, Error, Subscribe,
                             Unsubscribe, Live, DeviceUpdate, CommandUpdate>;

// The "type" string of each message.
template <class T> struct MessageTraits;
#define RAMS_JSON_MESSAGE_TYPE(T, name) \
  template <> struct MessageTraits<T> { static constexpr const char* type = name; };
RAMS_JSON_MESSAGE_TYPE(GatewayHello, "gateway_hello")
RAMS_JSON_MESSAGE_TYPE(DeviceHello, "device_hello")
RAMS_JSON_MESSAGE_TYPE(MeasurementBatch, "measurement_batch")
RAMS_JSON_MESSAGE_TYPE(DeviceStatus, "device_status")
RAMS_JSON_MESSAGE_TYPE(CalibrationProgress, "calibration_progress")
RAMS_JSON_MESSAGE_TYPE(CalibrationResult, "calibration_result")
RAMS_JSON_MESSAGE_TYPE(Event, "event")
RAMS_JSON_MESSAGE_TYPE(CommandResult, "command_result")
RAMS_JSON_MESSAGE_TYPE(Welcome, "welcome")
RAMS_JSON_MESSAGE_TYPE(Ack, "ack")
RAMS_JSON_MESSAGE_TYPE(Command, "command")
RAMS_JSON_MESSAGE_TYPE(Error, "error")
RAMS_JSON_MESSAGE_TYPE(Subscribe, "subscribe")
RAMS_JSON_MESSAGE_TYPE(Unsubscribe, "unsubscribe")
RAMS_JSON_MESSAGE_TYPE(Live, "live")
RAMS_JSON_MESSAGE_TYPE(DeviceUpdate, "device_update")
RAMS_JSON_MESSAGE_TYPE(CommandUpdate, "command_update")
#undef RAMS_JSON_MESSAGE_TYPE

}  // namespace rams::proto::json
