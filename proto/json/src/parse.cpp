// Strict parser for hostile input: every field is type- and range-checked, every size is bounded, and the
// first problem found is reported with the path of the field. Nothing escapes as an exception.
// Over 400 lines: one short reader per message of proto/README.md §2 on the shared field reader (reader.hpp);
// a file per message would be twenty files of twenty lines.
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <utility>
#include <string>
#include <string_view>

#include "reader.hpp"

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

using detail::Field;
using detail::Reader;
using detail::readAxis;

// Bounds on physical quantities: wide enough for any real device, narrow enough to catch garbage.
using detail::kMaxAngleRad;
constexpr double kMaxRateRadps = 1e3;        // gyro bias
constexpr double kMaxRateHz = 1e6;           // sample / output rates
constexpr double kMaxAccelerationMps2 = 1e3; // circle centre in B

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
  m.axis = r.vector<3>("axis", true, 1.0 + command_limits::kAxisUnitTolerance, present);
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
  if (r.ok() && m.kind == EventKind::batches_lost && m.count == 0) {
    r.fail(ErrorCode::invalid_value, "count", "batches_lost needs the number of batches lost (> 0)");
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

void read(Reader& r, const json&, Command& m) {
  m.id = r.id("id");
  m.device = r.name("device");
  m.kind = r.enumeration("kind", CommandKind::zero);
  // absent args are an empty object, and must still satisfy the kind (set_axis needs an axis)
  const json* args = r.object("args", false);
  if (r.ok()) {
    auto parsed = parseCommandArgs(m.kind, args != nullptr ? *args : json());
    if (auto* bad = std::get_if<ParseError>(&parsed)) {
      r.error().code = bad->code;
      r.error().field = bad->field;
      r.error().message = bad->message;
    } else {
      m.arguments = std::move(std::get<CommandArgs>(parsed));
    }
  }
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
