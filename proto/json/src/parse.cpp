// Strict parser for hostile input: every field is type- and range-checked, every size is bounded, and the
// first problem found is reported with the path of the field. Nothing escapes as an exception.
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <utility>
#include <string>
#include <string_view>

#include "rams/proto/json/codec.hpp"
#include "rams/proto/json/names.hpp"

namespace rams::proto::json {
namespace {

using nlohmann::json;

// Deepest nesting of arrays/objects, scanning outside strings; stops early once over the limit, so that
// deep hostile input never reaches the JSON library.
bool nestingWithin(std::string_view text, std::size_t limit) {
  std::size_t depth = 0;
  bool in_string = false;
  bool escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) escaped = false;
      else if (c == '\\') escaped = true;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > limit) return false;
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
  return true;
}

// A field or an element of an array field, named (as a path) only when an error needs it: building the
// path for every sample of a batch would cost more than checking the sample.
struct Field {
  const char* key;
  std::size_t index = static_cast<std::size_t>(-1);
};

// Reads the fields of one JSON object; remembers the first error and then returns defaults.
class Reader {
 public:
  Reader(const json& object, const Limits& limits, ParseError& error, std::string prefix = "")
      : object_(object), limits_(limits), error_(error), prefix_(std::move(prefix)) {}

  bool ok() const { return error_.message.empty(); }
  const Limits& limits() const { return limits_; }
  ParseError& error() { return error_; }

  std::string path(std::string_view key) const { return prefix_ + std::string(key); }

  void fail(ErrorCode code, const std::string& field, const std::string& why) {
    if (!ok()) return;
    error_.code = code;
    error_.field = field;
    error_.message = (field.empty() ? std::string("message") : field) + ": " + why;
  }

  // The field, or nullptr (after recording missing_field when required).
  const json* find(const char* key, bool required) {
    if (!ok()) return nullptr;
    const auto it = object_.find(key);
    if (it == object_.end() || (it->is_null() && !required)) {
      if (required) fail(ErrorCode::missing_field, path(key), "required field is missing");
      return nullptr;
    }
    return &*it;
  }

  std::string text(const char* key, bool required, std::size_t max_length, bool non_empty) {
    const json* value = find(key, required);
    if (value == nullptr) return {};
    if (!value->is_string()) {
      fail(ErrorCode::wrong_type, path(key), "must be a string");
      return {};
    }
    const auto& s = value->get_ref<const std::string&>();
    if (s.size() > max_length) {
      fail(ErrorCode::too_large, path(key), "string longer than " + std::to_string(max_length) + " bytes");
      return {};
    }
    if (non_empty && s.empty()) {
      fail(ErrorCode::invalid_value, path(key), "must not be empty");
      return {};
    }
    return s;
  }
  // Required non-empty identifier (command id).
  std::string id(const char* key) { return text(key, true, limits_.max_id_length, true); }
  // A device serial or gateway id (names.hpp); optional ones may be absent or "".
  std::string name(const char* key, bool required = true) {
    std::string value = text(key, required, limits_.max_id_length, required);
    if (!ok() || (!required && value.empty())) return value;
    if (!isValidName(value)) fail(ErrorCode::invalid_value, path(key), "must be " + std::string(kNameRule));
    return value;
  }
  // Optional human text, "" when absent.
  std::string note(const char* key) { return text(key, false, limits_.max_text_length, false); }

  template <class Int>
  Int integer(const char* key, bool required, Int minimum = std::numeric_limits<Int>::min(),
              Int maximum = std::numeric_limits<Int>::max(), Int fallback = 0) {
    const json* value = find(key, required);
    if (value == nullptr) return fallback;
    Int result = fallback;
    integerValue(*value, Field{key}, minimum, maximum, result);
    return result;
  }

  template <class Int>
  bool integerValue(const json& value, const Field& field, Int minimum, Int maximum, Int& result) {
    if (!value.is_number_integer()) {
      fail(ErrorCode::wrong_type, field, "must be an integer");
      return false;
    }
    bool in_range = false;
    if (value.is_number_unsigned()) {
      const auto u = value.get<std::uint64_t>();
      in_range = std::cmp_greater_equal(u, minimum) && std::cmp_less_equal(u, maximum);
      if (in_range) result = static_cast<Int>(u);
    } else {
      const auto s = value.get<std::int64_t>();
      in_range = std::cmp_greater_equal(s, minimum) && std::cmp_less_equal(s, maximum);
      if (in_range) result = static_cast<Int>(s);
    }
    if (!in_range) {
      fail(ErrorCode::out_of_range, field,
           "must be in [" + std::to_string(minimum) + ", " + std::to_string(maximum) + "]");
    }
    return in_range;
  }

  double number(const char* key, bool required, double minimum, double maximum) {
    const json* value = find(key, required);
    if (value == nullptr) return 0;
    double result = 0;
    numberValue(*value, Field{key}, minimum, maximum, result);
    return result;
  }

  bool numberValue(const json& value, const Field& field, double minimum, double maximum,
                   double& result) {
    if (!value.is_number()) {
      fail(ErrorCode::wrong_type, field, "must be a number");
      return false;
    }
    const double x = value.get<double>();
    if (!std::isfinite(x)) {
      fail(ErrorCode::out_of_range, field, "number is not finite");
      return false;
    }
    if (x < minimum || x > maximum) {
      fail(ErrorCode::out_of_range, field,
           "must be in [" + formatNumber(minimum) + ", " + formatNumber(maximum) + "]");
      return false;
    }
    result = x;
    return true;
  }

  bool boolean(const char* key, bool required) {
    const json* value = find(key, required);
    if (value == nullptr) return false;
    if (!value->is_boolean()) {
      fail(ErrorCode::wrong_type, path(key), "must be true or false");
      return false;
    }
    return value->get<bool>();
  }

  template <class Enum>
  Enum enumeration(const char* key, Enum fallback, bool required = true) {
    const json* value = find(key, required);
    if (value == nullptr) return fallback;
    if (!value->is_string()) {
      fail(ErrorCode::wrong_type, path(key), "must be a string");
      return fallback;
    }
    Enum result = fallback;
    if (!fromName(value->get_ref<const std::string&>(), result)) {
      fail(ErrorCode::invalid_value, path(key), "unknown value \"" + shortened(value->get_ref<const std::string&>()) + "\"");
    }
    return result;
  }

  // Array of at most max_items entries, or nullptr.
  const json* array(const char* key, bool required, std::size_t max_items) {
    const json* value = find(key, required);
    if (value == nullptr) return nullptr;
    if (!value->is_array()) {
      fail(ErrorCode::wrong_type, path(key), "must be an array");
      return nullptr;
    }
    if (value->size() > max_items) {
      fail(ErrorCode::too_large, path(key), "more than " + std::to_string(max_items) + " entries");
      return nullptr;
    }
    return value;
  }

  const json* object(const char* key, bool required) {
    const json* value = find(key, required);
    if (value == nullptr) return nullptr;
    if (!value->is_object()) {
      fail(ErrorCode::wrong_type, path(key), "must be an object");
      return nullptr;
    }
    return value;
  }

  // Fixed-length vector of finite numbers, each within [-bound, bound].
  template <std::size_t N>
  std::array<double, N> vector(const char* key, bool required, double bound, bool& present) {
    std::array<double, N> result{};
    present = false;
    const json* value = array(key, required, N);
    if (value == nullptr) return result;
    if (value->size() != N) {
      fail(ErrorCode::invalid_value, path(key), "must have exactly " + std::to_string(N) + " entries");
      return result;
    }
    for (std::size_t i = 0; i < N; ++i) {
      if (!numberValue((*value)[i], Field{key, i}, -bound, bound, result[i])) return result;
    }
    present = true;
    return result;
  }

  std::string name(const Field& field) const {
    return field.index == static_cast<std::size_t>(-1) ? path(field.key) : indexed(field.key, field.index);
  }
  void fail(ErrorCode code, const Field& field, const std::string& why) {
    if (ok()) fail(code, name(field), why);
  }

  std::string indexed(const char* key, std::size_t i) const {
    return path(key) + "[" + std::to_string(i) + "]";
  }

  static std::string formatNumber(double x) {
    std::string s = std::to_string(x);
    while (s.size() > 1 && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
    return s;
  }
  static std::string shortened(const std::string& s) { return s.size() > 40 ? s.substr(0, 40) + "..." : s; }

 private:
  const json& object_;
  const Limits& limits_;
  ParseError& error_;
  std::string prefix_;
};

// Bounds on physical quantities: wide enough for any real device, narrow enough to catch garbage.
constexpr double kMaxAngleRad = 1e6;         // unwrapped angle: more than 150,000 turns is garbage
constexpr double kMaxRateRadps = 1e3;        // gyro bias
constexpr double kMaxRateHz = 1e6;           // sample / output rates
constexpr double kMaxAccelerationMps2 = 1e3; // circle centre in B
constexpr double kUnitTolerance = 1e-3;      // |axis| must be 1 within this

bool readAxis(Reader& r, const char* key, bool required, std::optional<std::array<double, 3>>& axis) {
  bool present = false;
  const auto v = r.vector<3>(key, required, 1.0 + kUnitTolerance, present);
  if (!present) return r.ok();
  const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (std::abs(norm - 1.0) > kUnitTolerance) {
    r.fail(ErrorCode::invalid_value, r.path(key), "must be a unit vector (norm " + Reader::formatNumber(norm) + ")");
    return false;
  }
  axis = v;
  return true;
}

void readOptionalVector(Reader& r, const char* key, double bound, std::optional<std::array<double, 3>>& out) {
  bool present = false;
  const auto v = r.vector<3>(key, false, bound, present);
  if (present) out = v;
}

template <class T, class Check>
void readColumn(Reader& r, const json& value, const char* key, std::size_t count, std::vector<T>& out,
                Check&& check) {
  if (!r.ok()) return;
  if (!value.is_array()) {
    r.fail(ErrorCode::wrong_type, r.path(key), "must be an array");
    return;
  }
  if (value.size() != count) {
    r.fail(ErrorCode::count_mismatch, r.path(key),
           "has " + std::to_string(value.size()) + " entries but count is " + std::to_string(count));
    return;
  }
  out.resize(count);
  for (std::size_t i = 0; i < count; ++i) {
    if (!check(value[i], Field{key, i}, out[i])) return;
  }
}

void readColumns(Reader& r, const json& object, MeasurementColumns& samples) {
  if (!r.ok()) return;
  const auto count = r.integer<std::uint64_t>("count", true, 0, r.limits().max_samples_per_batch);
  if (!r.ok()) {
    if (r.error().code == ErrorCode::out_of_range) r.error().code = ErrorCode::too_large;
    return;
  }
  const char* keys[] = {"t_ns", "angle_rad", "sigma_rad", "stationary", "bias_radps", "status"};
  const json* columns[6] = {};
  for (int i = 0; i < 6; ++i) {
    const auto it = object.find(keys[i]);
    if (it == object.end()) {
      r.fail(ErrorCode::missing_field, r.path(keys[i]), "required field is missing");
      return;
    }
    columns[i] = &*it;
  }
  const auto n = static_cast<std::size_t>(count);
  readColumn(r, *columns[0], keys[0], n, samples.t_ns, [&](const json& v, const Field& f, std::int64_t& x) {
    return r.integerValue<std::int64_t>(v, f, 0, std::numeric_limits<std::int64_t>::max(), x);
  });
  readColumn(r, *columns[1], keys[1], n, samples.angle_rad, [&](const json& v, const Field& f, double& x) {
    return r.numberValue(v, f, -kMaxAngleRad, kMaxAngleRad, x);
  });
  readColumn(r, *columns[2], keys[2], n, samples.sigma_rad, [&](const json& v, const Field& f, double& x) {
    return r.numberValue(v, f, 0, kMaxAngleRad, x);
  });
  readColumn(r, *columns[3], keys[3], n, samples.stationary,
             [&](const json& v, const Field& f, std::uint8_t& x) {
               return r.integerValue<std::uint8_t>(v, f, 0, 1, x);
             });
  readColumn(r, *columns[4], keys[4], n, samples.bias_radps, [&](const json& v, const Field& f, double& x) {
    return r.numberValue(v, f, -kMaxRateRadps, kMaxRateRadps, x);
  });
  readColumn(r, *columns[5], keys[5], n, samples.status, [&](const json& v, const Field& f, std::uint16_t& x) {
    return r.integerValue<std::uint16_t>(v, f, 0, 0xFFFF, x);
  });
}

// Optional array of at most max_items strings, each at most max_length bytes (absent: empty).
std::vector<std::string> readTextList(Reader& r, const char* key, std::size_t max_items, std::size_t max_length) {
  std::vector<std::string> out;
  const json* list = r.array(key, false, max_items);
  if (list == nullptr) return out;
  for (std::size_t i = 0; i < list->size() && r.ok(); ++i) {
    const json& entry = (*list)[i];
    if (!entry.is_string()) {
      r.fail(ErrorCode::wrong_type, r.indexed(key, i), "must be a string");
    } else if (entry.get_ref<const std::string&>().size() > max_length) {
      r.fail(ErrorCode::too_large, r.indexed(key, i), "string longer than " + std::to_string(max_length) + " bytes");
    } else {
      out.push_back(entry.get<std::string>());
    }
  }
  return out;
}

std::vector<std::string> readDeviceList(Reader& r) {
  std::vector<std::string> devices;
  const json* list = r.array("devices", true, r.limits().max_devices_per_request);
  if (list == nullptr) return devices;
  if (list->empty()) {
    r.fail(ErrorCode::invalid_value, r.path("devices"), "must name at least one device (\"*\" = all)");
    return devices;
  }
  devices.reserve(list->size());
  for (std::size_t i = 0; i < list->size(); ++i) {
    const json& entry = (*list)[i];
    if (!entry.is_string()) {
      r.fail(ErrorCode::wrong_type, r.indexed("devices", i), "must be a string");
      return devices;
    }
    const auto& s = entry.get_ref<const std::string&>();
    if (s.empty() || s.size() > r.limits().max_id_length) {
      r.fail(s.empty() ? ErrorCode::invalid_value : ErrorCode::too_large, r.indexed("devices", i),
             "must be 1.." + std::to_string(r.limits().max_id_length) + " bytes");
      return devices;
    }
    if (s != "*" && !isValidName(s)) {
      r.fail(ErrorCode::invalid_value, r.indexed("devices", i), "must be \"*\" or " + std::string(kNameRule));
      return devices;
    }
    devices.push_back(s);
  }
  return devices;
}

constexpr std::int64_t kMaxTime = std::numeric_limits<std::int64_t>::max();
// Batch sequence numbers are u63: the server stores them as SQLite's signed 64-bit integer, so a larger value
// would turn negative there; refused here, at the wire, on both sides.
constexpr std::uint64_t kMaxSeq = static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max());

void read(Reader& r, const json&, GatewayHello& m) {
  m.gateway_id = r.name("gateway_id");
  m.token = r.text("token", true, r.limits().max_text_length, true);
  m.software_version = r.note("software_version");
  m.min_version = r.integer<int>("min_version", true, 1, 1 << 20);
  m.max_version = r.integer<int>("max_version", true, 1, 1 << 20);
  if (r.ok() && m.min_version > m.max_version) {
    r.fail(ErrorCode::invalid_value, "max_version", "must not be below min_version");
  }
}

void read(Reader& r, const json&, DeviceHello& m) {
  m.device = r.name("device");
  m.firmware_version = r.note("firmware_version");
  m.accel_chip_id = r.integer<std::uint32_t>("accel_chip_id", true);
  m.gyro_chip_id = r.integer<std::uint32_t>("gyro_chip_id", true);
  m.sample_rate_hz = r.number("sample_rate_hz", true, 0, kMaxRateHz);
  m.output_rate_hz = r.number("output_rate_hz", true, 0, kMaxRateHz);
  m.raw_streaming = r.boolean("raw_streaming", false);
  readAxis(r, "axis", false, m.axis);
  readOptionalVector(r, "centre_mps2", kMaxAccelerationMps2, m.centre_mps2);
  readOptionalVector(r, "zero_reference_mps2", kMaxAccelerationMps2, m.zero_reference_mps2);
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
  m.invert = r.boolean("invert", false);
  m.proposal_pending = r.boolean("proposal_pending", false);
  m.calibrating = r.boolean("calibrating", false);
  m.zero_source = r.enumeration("zero_source", ZeroSource::unknown, false);
}

void read(Reader& r, const json& object, MeasurementBatch& m) {
  m.device = r.name("device");
  m.seq = r.integer<std::uint64_t>("seq", true, 1, kMaxSeq);
  readColumns(r, object, m.samples);
}

void read(Reader& r, const json&, DeviceStatus& m) {
  m.device = r.name("device");
  m.link = r.enumeration("link", LinkState::down);
  if (const json* stats = r.object("stats", true)) {
    Reader s(*stats, r.limits(), r.error(), "stats.");
    m.stats.frames = s.integer<std::uint64_t>("frames", true);
    m.stats.crc_errors = s.integer<std::uint64_t>("crc_errors", true);
    m.stats.oversize = s.integer<std::uint64_t>("oversize", true);
    m.stats.unknown_type = s.integer<std::uint64_t>("unknown_type", true);
    m.stats.malformed = s.integer<std::uint64_t>("malformed", true);
    m.stats.bad_version = s.integer<std::uint64_t>("bad_version", false);
    m.stats.cobs_errors = s.integer<std::uint64_t>("cobs_errors", false);
    m.stats.runts = s.integer<std::uint64_t>("runts", false);
    m.stats.dropped_bytes = s.integer<std::uint64_t>("dropped_bytes", true);
  }
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
}

void read(Reader& r, const json&, CalibrationProgress& m) {
  m.device = r.name("device");
  m.command_id = r.text("command_id", false, r.limits().max_id_length, false);
  m.positions_captured = r.integer<std::uint32_t>("positions_captured", true, 0, 1000);
  m.positions_needed = r.integer<std::uint32_t>("positions_needed", true, 1, 1000);
  m.stationary = r.boolean("stationary", true);
  m.active = r.boolean("active", true);
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
}

void read(Reader& r, const json&, CalibrationResult& m) {
  m.device = r.name("device");
  m.command_id = r.text("command_id", false, r.limits().max_id_length, false);
  m.accepted = r.boolean("accepted", true);
  m.reason = r.text("reason", true, r.limits().max_id_length, true);
  const bool state_given = r.find("state", false) != nullptr;
  m.state = r.enumeration("state", m.accepted ? CalibrationState::applied : CalibrationState::rejected, false);
  if (r.ok() && state_given) {
    const bool has_axis = m.state == CalibrationState::proposed || m.state == CalibrationState::applied;
    if (m.accepted != has_axis) {
      r.fail(ErrorCode::invalid_value, "accepted", "must be true exactly when state is proposed or applied");
    }
  }
  if (r.ok() && (m.state == CalibrationState::rejected) == (m.reason == "none")) {
    r.fail(ErrorCode::invalid_value, "reason", "must be \"none\" exactly when the calibration was not rejected");
  }
  m.warnings = r.integer<std::uint32_t>("warnings", false, 0, 0xFFFF);
  bool present = false;
  m.axis = r.vector<3>("axis", true, 1.0 + kUnitTolerance, present);
  if (r.ok() && m.accepted) {
    std::optional<std::array<double, 3>> unit;
    readAxis(r, "axis", true, unit);
  }
  m.centre_mps2 = r.vector<3>("centre_mps2", true, kMaxAccelerationMps2, present);
  if (const json* quality = r.object("quality", true)) {
    Reader q(*quality, r.limits(), r.error(), "quality.");
    m.quality.plane_residual_mps2 = q.number("plane_residual_mps2", true, 0, kMaxAccelerationMps2);
    m.quality.spread_rad = q.number("spread_rad", true, 0, 2 * std::numbers::pi);
    m.quality.elevation_rad = q.number("elevation_rad", true, -std::numbers::pi / 2, std::numbers::pi / 2);
    m.quality.gyro_axis_angle_rad = q.number("gyro_axis_angle_rad", true, -1, std::numbers::pi);
    m.quality.axis_sigma_rad = q.number("axis_sigma_rad", false, 0, std::numbers::pi);
    m.quality.positions_used = q.integer<std::uint32_t>("positions_used", true, 0, 1000);
  }
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
  m.weak = r.boolean("weak", false);
  // 16: one entry per warning bit at most.
  m.weak_reasons = readTextList(r, "weak_reasons", 16, r.limits().max_id_length);
  m.advice = readTextList(r, "advice", 16, r.limits().max_text_length);
  if (r.ok() && m.weak == m.weak_reasons.empty()) {
    r.fail(ErrorCode::invalid_value, "weak_reasons", "must name the reasons exactly when weak is true");
  }
  m.zero_action = r.enumeration("zero_action", ZeroAction::kept, false);
}

void read(Reader& r, const json&, Event& m) {
  m.device = r.name("device");
  m.kind = r.enumeration("kind", EventKind::fault);
  m.code = r.text("code", false, r.limits().max_id_length, false);
  const json* active = r.find("active", false);
  m.active = active == nullptr || r.boolean("active", true);
  m.count = r.integer<std::uint64_t>("count", false);
  m.message = r.note("message");
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
  if (r.ok() && m.kind == EventKind::measurements_dropped && m.count == 0) {
    r.fail(ErrorCode::invalid_value, "count", "measurements_dropped needs the number dropped (> 0)");
  }
  if (r.ok() && m.kind == EventKind::fault && m.code.empty()) {
    r.fail(ErrorCode::missing_field, "code", "a fault event must name the fault");
  }
}

void read(Reader& r, const json&, CommandResult& m) {
  m.id = r.id("id");
  m.device = r.name("device");
  m.state = r.enumeration("state", CommandState::failed);
  m.code = r.text("code", true, r.limits().max_id_length, true);
  m.message = r.note("message");
}

void read(Reader& r, const json&, Welcome& m) {
  m.version = r.integer<int>("version", true, kMinProtocolVersion, kProtocolVersion);
  m.min_version = r.integer<int>("min_version", true, 1, 1 << 20);
  m.max_version = r.integer<int>("max_version", true, 1, 1 << 20);
  m.server_time_ns = r.integer<std::int64_t>("server_time_ns", true, 0, kMaxTime);
  const json* committed = r.array("committed", false, r.limits().max_devices_per_request);
  if (committed == nullptr) return;
  m.committed.reserve(committed->size());
  for (std::size_t i = 0; i < committed->size() && r.ok(); ++i) {
    const json& entry = (*committed)[i];
    const std::string field = r.indexed("committed", i);
    if (!entry.is_object()) {
      r.fail(ErrorCode::wrong_type, field, "must be an object");
      return;
    }
    Reader e(entry, r.limits(), r.error(), field + ".");
    CommittedSeq seq;
    seq.device = e.name("device");
    seq.seq = e.integer<std::uint64_t>("seq", true, 0, kMaxSeq);
    m.committed.push_back(std::move(seq));
  }
}

void read(Reader& r, const json&, Ack& m) {
  m.device = r.name("device");
  m.seq = r.integer<std::uint64_t>("seq", true, 0, kMaxSeq);
}

// Arguments the gateway must turn into binary commands are checked here, so that a bad command is refused
// at the first hop; other keys are ignored like unknown fields.
void readCommandArgs(Reader& r, const json& args, CommandKind kind) {
  Reader a(args, r.limits(), r.error(), "args.");
  if (kind == CommandKind::set_axis) {
    std::optional<std::array<double, 3>> axis;
    readAxis(a, "axis", true, axis);
    bool centre_present = false;
    a.vector<3>("centre_mps2", false, kMaxAccelerationMps2, centre_present);
    a.boolean("invert", false);
  } else if (kind == CommandKind::set_config) {  // fields of the binary set_config; absent = unchanged
    a.boolean("invert", false);
    a.number("output_rate_hz", false, 0, kMaxRateHz);
    a.boolean("raw_streaming", false);
    a.number("stationary_rate_threshold_radps", false, 0, kMaxRateRadps);
    a.number("stationary_accel_variance_m2ps4", false, 0, kMaxAccelerationMps2 * kMaxAccelerationMps2);
    a.number("min_position_separation_rad", false, 0, std::numbers::pi);
  } else if (kind == CommandKind::calibrate) {
    const auto needed = a.integer<std::uint32_t>("positions_needed", false, 0, 255);
    if (a.ok() && needed != 0 && needed < 3) {
      a.fail(ErrorCode::out_of_range, a.path("positions_needed"), "must be 0 (device default) or at least 3");
    }
  } else if (kind == CommandKind::accept_calibration) {
    a.boolean("accept_weak", false);
    a.boolean("reset_zero", false);
  }
}

void read(Reader& r, const json&, Command& m) {
  m.id = r.id("id");
  m.device = r.name("device");
  m.kind = r.enumeration("kind", CommandKind::zero);
  // absent args are an empty object, and must still satisfy the kind (set_axis needs an axis)
  static const json kNoArguments = json::object();
  const json* args = r.object("args", false);
  if (r.ok()) readCommandArgs(r, args != nullptr ? *args : kNoArguments, m.kind);
  if (r.ok() && args != nullptr) m.args = *args;
  m.timeout_ms = r.integer<std::uint32_t>("timeout_ms", true, 1, 24u * 3600u * 1000u);
}

void read(Reader& r, const json&, Error& m) {
  m.code = r.enumeration("code", ErrorCode::internal);
  m.message = r.note("message");
  m.field = r.note("field");
  m.ref = r.note("ref");
  m.min_version = r.integer<int>("min_version", false, 1, 1 << 20, kMinProtocolVersion);
  m.max_version = r.integer<int>("max_version", false, 1, 1 << 20, kProtocolVersion);
}

void read(Reader& r, const json&, Subscribe& m) {
  m.devices = readDeviceList(r);
  m.max_rate_hz = r.number("max_rate_hz", false, 0, kMaxRateHz);
}

void read(Reader& r, const json&, Unsubscribe& m) { m.devices = readDeviceList(r); }

void read(Reader& r, const json&, Live& m) {
  const json* batches = r.array("batches", true, r.limits().max_live_batches);
  if (batches == nullptr) return;
  m.batches.reserve(batches->size());
  for (std::size_t i = 0; i < batches->size() && r.ok(); ++i) {
    const json& entry = (*batches)[i];
    const std::string field = r.indexed("batches", i);
    if (!entry.is_object()) {
      r.fail(ErrorCode::wrong_type, field, "must be an object");
      return;
    }
    Reader e(entry, r.limits(), r.error(), field + ".");
    LiveBatch batch;
    batch.device = e.name("device");
    batch.decimation = e.integer<std::uint32_t>("decimation", true, 1, std::numeric_limits<std::uint32_t>::max());
    readColumns(e, entry, batch.samples);
    m.batches.push_back(std::move(batch));
  }
}

void read(Reader& r, const json&, DeviceUpdate& m) {
  m.device = r.name("device");
  m.name = r.text("name", false, r.limits().max_id_length, false);
  m.gateway_id = r.name("gateway_id", false);
  m.link = r.enumeration("link", LinkState::down);
  m.last_seen_ns = r.integer<std::int64_t>("last_seen_ns", false, 0, kMaxTime);
  m.firmware_version = r.note("firmware_version");
  readAxis(r, "axis", false, m.axis);
}

void read(Reader& r, const json&, CommandUpdate& m) {
  m.id = r.id("id");
  m.device = r.name("device");
  m.kind = r.enumeration("kind", CommandKind::zero);
  m.phase = r.enumeration("phase", CommandPhase::pending);
  m.code = r.text("code", false, r.limits().max_id_length, false);
  m.message = r.note("message");
  m.t_ns = r.integer<std::int64_t>("t_ns", true, 0, kMaxTime);
}

template <class T>
ParseResult readAs(const json& object, const Limits& limits, ParseError& error) {
  Reader r(object, limits, error);
  T message;
  read(r, object, message);
  if (!r.ok()) return error;
  return Message{std::move(message)};
}

using ReadFunction = ParseResult (*)(const json&, const Limits&, ParseError&);

template <class... T>
ReadFunction findReader(std::string_view type, std::variant<T...>*) {
  ReadFunction found = nullptr;
  (void)((type == MessageTraits<T>::type ? (found = &readAs<T>, true) : false) || ...);
  return found;
}

ParseError failure(ErrorCode code, std::string field, std::string message, std::string type = "") {
  return ParseError{code, std::move(field), std::move(message), std::move(type)};
}

ParseResult parseUnchecked(std::string_view text, const Limits& limits) {
  if (text.size() > limits.max_message_bytes) {
    return failure(ErrorCode::too_large, "",
                   "message of " + std::to_string(text.size()) + " bytes exceeds the limit of " +
                       std::to_string(limits.max_message_bytes));
  }
  if (!nestingWithin(text, limits.max_nesting_depth)) {
    return failure(ErrorCode::too_large, "",
                   "message nests deeper than " + std::to_string(limits.max_nesting_depth) + " levels");
  }
  const json document = json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (document.is_discarded()) return failure(ErrorCode::bad_json, "", "message is not valid JSON");
  if (!document.is_object()) return failure(ErrorCode::not_object, "", "message must be a JSON object");

  ParseError error;
  Reader envelope(document, limits, error);
  const std::string type = envelope.text("type", true, limits.max_id_length, true);
  if (!envelope.ok()) return error;
  error.type = type;
  const auto version_it = document.find("v");
  if (version_it == document.end()) {
    return failure(ErrorCode::missing_field, "v", "v: required field is missing", type);
  }
  if (!version_it->is_number_integer()) {
    return failure(ErrorCode::wrong_type, "v", "v: must be an integer", type);
  }
  const ReadFunction reader = findReader(type, static_cast<Message*>(nullptr));
  if (reader == nullptr) {
    return failure(ErrorCode::unknown_type, "type", "type: unknown message type \"" + Reader::shortened(type) + "\"",
                   type);
  }
  const bool frozen_layout = type == MessageTraits<GatewayHello>::type;
  const bool version_known = version_it->is_number_unsigned() &&
                             version_it->get<std::uint64_t>() >= static_cast<std::uint64_t>(kMinProtocolVersion);
  const bool version_ok =
      version_known && (frozen_layout || version_it->get<std::uint64_t>() <= static_cast<std::uint64_t>(kProtocolVersion));
  if (!version_ok) {
    return failure(ErrorCode::unsupported_version, "v",
                   "v: version " + version_it->dump() + " not supported (supported " +
                       std::to_string(kMinProtocolVersion) + ".." + std::to_string(kProtocolVersion) + ")",
                   type);
  }
  return reader(document, limits, error);
}

}  // namespace

ParseResult parseMessage(std::string_view text, const Limits& limits) noexcept {
  try {
    return parseUnchecked(text, limits);
  } catch (const std::bad_alloc&) {
    return failure(ErrorCode::too_large, "", "message: out of memory while parsing");
  } catch (const std::exception& e) {
    return failure(ErrorCode::bad_json, "", std::string("message: rejected (") + e.what() + ")");
  }
}

}  // namespace rams::proto::json
