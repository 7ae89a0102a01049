// Canonical serializer: fixed key order, no whitespace, shortest round-trip numbers. Written by hand (not
// through nlohmann::json) so that batches go straight from the columns into the output buffer.
// Over 400 lines: one short writer per message of proto/README.md §2 on one output buffer, as parse.cpp.
#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>
#include <string_view>

#include "rams/proto/json/codec.hpp"

namespace rams::proto::json {
namespace {

// Length of the valid UTF-8 sequence starting at text[i], or 0 if it is not valid.
std::size_t utf8SequenceLength(std::string_view text, std::size_t i) {
  const auto byte = [&](std::size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char lead = byte(i);
  std::size_t length = 0;
  std::uint32_t minimum = 0;
  std::uint32_t code = 0;
  if (lead < 0x80) return 1;
  if ((lead & 0xE0) == 0xC0) { length = 2; minimum = 0x80; code = lead & 0x1F; }
  else if ((lead & 0xF0) == 0xE0) { length = 3; minimum = 0x800; code = lead & 0x0F; }
  else if ((lead & 0xF8) == 0xF0) { length = 4; minimum = 0x10000; code = lead & 0x07; }
  else return 0;
  if (i + length > text.size()) return 0;
  for (std::size_t k = 1; k < length; ++k) {
    if ((byte(i + k) & 0xC0) != 0x80) return 0;
    code = (code << 6) | (byte(i + k) & 0x3F);
  }
  if (code < minimum || code > 0x10FFFF || (code >= 0xD800 && code <= 0xDFFF)) return 0;
  return length;
}

class Writer {
 public:
  explicit Writer(std::string& out) : out_(out) {}

  // Starts the object with "v" and "type".
  void begin(const char* type) {
    out_ += "{\"v\":";
    integer(kProtocolVersion);
    out_ += ",\"type\":";
    string(type);
  }
  void end() { out_ += '}'; }

  void key(const char* name) {
    if (!first_in_object_) out_ += ',';
    first_in_object_ = false;
    out_ += '"';
    out_ += name;
    out_ += "\":";
  }
  void openObject() {
    out_ += '{';
    first_in_object_ = true;
  }
  void closeObject() {
    out_ += '}';
    first_in_object_ = false;
  }

  // Invalid UTF-8 bytes become U+FFFD so the output is always valid JSON.
  void string(std::string_view text) {
    out_ += '"';
    for (std::size_t i = 0; i < text.size();) {
      const char c = text[i];
      const std::size_t length = utf8SequenceLength(text, i);
      if (length == 0) {
        out_ += "\\ufffd";
        ++i;
        continue;
      }
      if (length > 1) {
        out_.append(text.substr(i, length));
        i += length;
        continue;
      }
      switch (c) {
        case '"': out_ += "\\\""; break;
        case '\\': out_ += "\\\\"; break;
        case '\n': out_ += "\\n"; break;
        case '\r': out_ += "\\r"; break;
        case '\t': out_ += "\\t"; break;
        default:
          if (static_cast<unsigned char>(c) < 0x20) {
            static constexpr char kHex[] = "0123456789abcdef";
            out_ += "\\u00";
            out_ += kHex[(c >> 4) & 0xF];
            out_ += kHex[c & 0xF];
          } else {
            out_ += c;
          }
      }
      ++i;
    }
    out_ += '"';
  }

  template <class Int>
  void integer(Int value) {
    char buffer[24];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, value);
    out_.append(buffer, result.ptr);
  }

  // Shortest round-trip digits, laid out like ECMAScript Number.prototype.toString (what JSON.stringify
  // writes), so the dashboard and this library produce the same text.
  void number(double value) {
    if (!std::isfinite(value)) {
      out_ += "null";
      return;
    }
    if (value == 0) {
      out_ += '0';
      return;
    }
    char buffer[40];
    const auto result = std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::scientific);
    const std::string_view scientific(buffer, static_cast<std::size_t>(result.ptr - buffer));
    const std::size_t e = scientific.find('e');
    std::string_view mantissa = scientific.substr(0, e);
    int exponent = 0;
    std::from_chars(scientific.data() + e + 1 + (scientific[e + 1] == '+'), scientific.data() + scientific.size(),
                    exponent);
    if (mantissa.front() == '-') {
      out_ += '-';
      mantissa.remove_prefix(1);
    }
    char digits[24];
    std::size_t k = 0;
    for (const char c : mantissa) {
      if (c != '.') digits[k++] = c;
    }
    const int n = exponent + 1;  // position of the decimal point relative to the digits
    const int count = static_cast<int>(k);
    if (count <= n && n <= 21) {
      out_.append(digits, k);
      out_.append(static_cast<std::size_t>(n - count), '0');
    } else if (0 < n && n <= 21) {
      out_.append(digits, static_cast<std::size_t>(n));
      out_ += '.';
      out_.append(digits + n, static_cast<std::size_t>(count - n));
    } else if (-6 < n && n <= 0) {
      out_ += "0.";
      out_.append(static_cast<std::size_t>(-n), '0');
      out_.append(digits, k);
    } else {
      out_ += digits[0];
      if (count > 1) {
        out_ += '.';
        out_.append(digits + 1, k - 1);
      }
      out_ += exponent < 0 ? "e-" : "e+";
      integer(exponent < 0 ? -exponent : exponent);
    }
  }

  void boolean(bool value) { out_ += value ? "true" : "false"; }

  template <class T, class Emit>
  void array(const T& items, Emit&& emit) {
    out_ += '[';
    bool first = true;
    for (const auto& item : items) {
      if (!first) out_ += ',';
      first = false;
      emit(item);
    }
    out_ += ']';
  }

  template <class T>
  void integers(const T& items) {
    array(items, [this](auto value) { this->integer(value); });
  }
  template <class T>
  void numbers(const T& items) {
    array(items, [this](double value) { this->number(value); });
  }
  void strings(const std::vector<std::string>& items) {
    array(items, [this](const std::string& value) { this->string(value); });
  }

  void columns(const MeasurementColumns& samples) {
    key("count");
    integer(samples.size());
    key("t_ns");
    integers(samples.t_ns);
    key("angle_rad");
    numbers(samples.angle_rad);
    key("sigma_rad");
    numbers(samples.sigma_rad);
    key("stationary");
    array(samples.stationary, [this](std::uint8_t value) { this->integer(static_cast<unsigned>(value)); });
    key("bias_radps");
    numbers(samples.bias_radps);
    key("status");
    array(samples.status, [this](std::uint16_t value) { this->integer(static_cast<unsigned>(value)); });
  }

  // Text this Writer produced earlier (a live entry serialized once for many browsers).
  void verbatim(std::string_view text) { out_ += text; }

  // JSON that came in through nlohmann (command args): its own dump, with invalid UTF-8 replaced.
  void raw(const nlohmann::json& value) {
    out_ += value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  }

 private:
  std::string& out_;
  bool first_in_object_ = false;
};

void write(Writer& w, const GatewayHello& m) {
  w.key("gateway_id"); w.string(m.gateway_id);
  w.key("token"); w.string(m.token);
  w.key("software_version"); w.string(m.software_version);
  w.key("min_version"); w.integer(m.min_version);
  w.key("max_version"); w.integer(m.max_version);
}

void write(Writer& w, const DeviceHello& m) {
  w.key("device"); w.string(m.device);
  w.key("firmware_version"); w.string(m.firmware_version);
  w.key("accel_chip_id"); w.integer(m.accel_chip_id);
  w.key("gyro_chip_id"); w.integer(m.gyro_chip_id);
  w.key("sample_rate_hz"); w.number(m.sample_rate_hz);
  w.key("output_rate_hz"); w.number(m.output_rate_hz);
  w.key("raw_streaming"); w.boolean(m.raw_streaming);
  if (m.axis) { w.key("axis"); w.numbers(*m.axis); }
  if (m.centre_mps2) { w.key("centre_mps2"); w.numbers(*m.centre_mps2); }
  if (m.zero_reference_mps2) { w.key("zero_reference_mps2"); w.numbers(*m.zero_reference_mps2); }
  w.key("t_ns"); w.integer(m.t_ns);
  w.key("invert"); w.boolean(m.invert);
  w.key("proposal_pending"); w.boolean(m.proposal_pending);
  w.key("calibrating"); w.boolean(m.calibrating);
  w.key("zero_source"); w.string(name(m.zero_source));
}

void write(Writer& w, const MeasurementBatch& m) {
  w.key("device"); w.string(m.device);
  w.key("seq"); w.integer(m.seq);
  w.columns(m.samples);
}

void write(Writer& w, const DeviceStatus& m) {
  w.key("device"); w.string(m.device);
  w.key("link"); w.string(name(m.link));
  w.key("stats");
  w.openObject();
  w.key("frames"); w.integer(m.stats.frames);
  w.key("crc_errors"); w.integer(m.stats.crc_errors);
  w.key("oversize"); w.integer(m.stats.oversize);
  w.key("unknown_type"); w.integer(m.stats.unknown_type);
  w.key("malformed"); w.integer(m.stats.malformed);
  w.key("bad_version"); w.integer(m.stats.bad_version);
  w.key("cobs_errors"); w.integer(m.stats.cobs_errors);
  w.key("runts"); w.integer(m.stats.runts);
  w.key("dropped_bytes"); w.integer(m.stats.dropped_bytes);
  w.closeObject();
  w.key("t_ns"); w.integer(m.t_ns);
}

void write(Writer& w, const CalibrationProgress& m) {
  w.key("device"); w.string(m.device);
  w.key("command_id"); w.string(m.command_id);
  w.key("positions_captured"); w.integer(m.positions_captured);
  w.key("positions_needed"); w.integer(m.positions_needed);
  w.key("stationary"); w.boolean(m.stationary);
  w.key("active"); w.boolean(m.active);
  w.key("t_ns"); w.integer(m.t_ns);
}

void write(Writer& w, const CalibrationResult& m) {
  w.key("device"); w.string(m.device);
  w.key("command_id"); w.string(m.command_id);
  w.key("accepted"); w.boolean(m.accepted);
  w.key("reason"); w.string(m.reason);
  w.key("warnings"); w.integer(m.warnings);
  w.key("axis"); w.numbers(m.axis);
  w.key("centre_mps2"); w.numbers(m.centre_mps2);
  w.key("quality");
  w.openObject();
  w.key("plane_residual_mps2"); w.number(m.quality.plane_residual_mps2);
  w.key("spread_rad"); w.number(m.quality.spread_rad);
  w.key("elevation_rad"); w.number(m.quality.elevation_rad);
  w.key("gyro_axis_angle_rad"); w.number(m.quality.gyro_axis_angle_rad);
  w.key("axis_sigma_rad"); w.number(m.quality.axis_sigma_rad);
  w.key("positions_used"); w.integer(m.quality.positions_used);
  w.closeObject();
  w.key("t_ns"); w.integer(m.t_ns);
  w.key("state"); w.string(name(m.state));
  w.key("weak"); w.boolean(m.weak);
  w.key("weak_reasons"); w.strings(m.weak_reasons);
  w.key("advice"); w.strings(m.advice);
  w.key("zero_action"); w.string(name(m.zero_action));
}

void write(Writer& w, const Event& m) {
  w.key("device"); w.string(m.device);
  w.key("kind"); w.string(name(m.kind));
  w.key("code"); w.string(m.code);
  w.key("active"); w.boolean(m.active);
  w.key("count"); w.integer(m.count);
  w.key("message"); w.string(m.message);
  w.key("t_ns"); w.integer(m.t_ns);
}

void write(Writer& w, const CommandResult& m) {
  w.key("id"); w.string(m.id);
  w.key("device"); w.string(m.device);
  w.key("state"); w.string(name(m.state));
  w.key("code"); w.string(m.code);
  w.key("message"); w.string(m.message);
}

void write(Writer& w, const Welcome& m) {
  w.key("version"); w.integer(m.version);
  w.key("min_version"); w.integer(m.min_version);
  w.key("max_version"); w.integer(m.max_version);
  w.key("server_time_ns"); w.integer(m.server_time_ns);
  w.key("committed");
  w.array(m.committed, [&w](const CommittedSeq& entry) {
    w.openObject();
    w.key("device"); w.string(entry.device);
    w.key("seq"); w.integer(entry.seq);
    w.closeObject();
  });
}

void write(Writer& w, const Ack& m) {
  w.key("device"); w.string(m.device);
  w.key("seq"); w.integer(m.seq);
}

void write(Writer& w, const Command& m) {
  w.key("id"); w.string(m.id);
  w.key("device"); w.string(m.device);
  w.key("kind"); w.string(name(m.kind));
  w.key("args"); w.raw(m.args.is_object() ? m.args : nlohmann::json::object());
  w.key("timeout_ms"); w.integer(m.timeout_ms);
}

void write(Writer& w, const Error& m) {
  w.key("code"); w.string(name(m.code));
  w.key("message"); w.string(m.message);
  w.key("field"); w.string(m.field);
  w.key("ref"); w.string(m.ref);
  w.key("min_version"); w.integer(m.min_version);
  w.key("max_version"); w.integer(m.max_version);
}

void write(Writer& w, const Subscribe& m) {
  w.key("devices"); w.strings(m.devices);
  w.key("max_rate_hz"); w.number(m.max_rate_hz);
}

void write(Writer& w, const Unsubscribe& m) {
  w.key("devices"); w.strings(m.devices);
}

void writeEntry(Writer& w, const LiveBatch& m) {
  w.openObject();
  w.key("device"); w.string(m.device);
  w.key("decimation"); w.integer(m.decimation);
  w.columns(m.samples);
  w.closeObject();
}

void write(Writer& w, const Live& m) {
  w.key("batches");
  w.array(m.batches, [&w](const LiveBatch& batch) { writeEntry(w, batch); });
}

void write(Writer& w, const DeviceUpdate& m) {
  w.key("device"); w.string(m.device);
  w.key("name"); w.string(m.name);
  w.key("gateway_id"); w.string(m.gateway_id);
  w.key("link"); w.string(name(m.link));
  w.key("last_seen_ns"); w.integer(m.last_seen_ns);
  w.key("firmware_version"); w.string(m.firmware_version);
  if (m.axis) { w.key("axis"); w.numbers(*m.axis); }
}

void write(Writer& w, const CommandUpdate& m) {
  w.key("id"); w.string(m.id);
  w.key("device"); w.string(m.device);
  w.key("kind"); w.string(name(m.kind));
  w.key("phase"); w.string(name(m.phase));
  w.key("code"); w.string(m.code);
  w.key("message"); w.string(m.message);
  w.key("t_ns"); w.integer(m.t_ns);
}

template <class T>
void writeMessage(std::string& out, const T& message) {
  Writer w(out);
  w.begin(MessageTraits<T>::type);
  write(w, message);
  w.end();
}

}  // namespace

void serializeTo(std::string& out, const Message& message) {
  std::visit([&out](const auto& m) { writeMessage(out, m); }, message);
}

void serializeTo(std::string& out, const MeasurementBatch& batch) { writeMessage(out, batch); }

void serializeTo(std::string& out, const LiveBatch& batch) {
  Writer w(out);
  writeEntry(w, batch);
}

void serializeLiveTo(std::string& out, const std::vector<const std::string*>& entries) {
  Writer w(out);
  w.begin(MessageTraits<Live>::type);
  w.key("batches");
  w.array(entries, [&w](const std::string* entry) { w.verbatim(*entry); });
  w.end();
}

std::string serialize(const Message& message) {
  std::string out;
  serializeTo(out, message);
  return out;
}

Error toError(const ParseError& error) {
  Error reply;
  reply.code = error.code;
  reply.message = error.message;
  reply.field = error.field;
  reply.ref = error.type;
  return reply;
}

}  // namespace rams::proto::json
