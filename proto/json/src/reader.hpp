#pragma once
// The field reader of the JSON parser (parse.cpp) and of the command arguments (command_args.cpp): reads the
// fields of one JSON object, type- and range-checked, and remembers the first problem with the field's path.
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "rams/proto/command_limits.hpp"
#include "rams/proto/json/codec.hpp"
#include "rams/proto/json/names.hpp"

namespace rams::proto::json::detail {

using nlohmann::json;

// The bound of an angle (rad) in a sample: an unwrapped angle of more than 150,000 turns is garbage.
inline constexpr double kMaxAngleRad = 1e6;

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

  // A command flag: true/false, or the integers 0/1 (proto/README.md, command args); absent = nullopt.
  std::optional<bool> flag(const char* key) {
    const json* value = find(key, false);
    if (value == nullptr) return std::nullopt;
    if (value->is_boolean()) return value->get<bool>();
    if (value->is_number_integer()) {
      // Parsed text gives unsigned for 0 and 1, a json built in code may hold them signed.
      const bool zero = value->is_number_unsigned() ? value->get<std::uint64_t>() == 0 : value->get<std::int64_t>() == 0;
      const bool one = value->is_number_unsigned() ? value->get<std::uint64_t>() == 1 : value->get<std::int64_t>() == 1;
      if (zero || one) return one;
    }
    fail(value->is_number() ? ErrorCode::out_of_range : ErrorCode::wrong_type, path(key),
         "must be true, false, 0 or 1");
    return std::nullopt;
  }

  // An optional number within a command_limits::Range; the error sentence states the range and its unit.
  std::optional<double> number(const command_limits::Range& range) {
    const json* value = find(range.field, false);
    if (value == nullptr) return std::nullopt;
    if (!value->is_number()) {
      fail(ErrorCode::wrong_type, path(range.field), "must be a number (" + describe(range) + ")");
      return std::nullopt;
    }
    const double x = value->get<double>();
    if (!range.contains(x)) {
      fail(ErrorCode::out_of_range, path(range.field), "must be " + describe(range));
      return std::nullopt;
    }
    return x;
  }
  // "> 0 and <= 3.14159265 rad"
  static std::string describe(const command_limits::Range& range) {
    return std::string(range.minimum_excluded ? "> " : ">= ") + formatLimit(range.minimum) + " and <= " +
           formatLimit(range.maximum) + " " + range.unit;
  }
  static std::string formatLimit(double x) {
    char text[32];
    std::snprintf(text, sizeof text, "%.9g", x);
    return text;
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

// A unit vector (|v| = 1 within command_limits::kAxisUnitTolerance).
inline bool readAxis(Reader& r, const char* key, bool required, std::optional<std::array<double, 3>>& axis) {
  constexpr double kTolerance = command_limits::kAxisUnitTolerance;
  bool present = false;
  const auto v = r.vector<3>(key, required, 1.0 + kTolerance, present);
  if (!present) return r.ok();
  const double norm = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  if (std::abs(norm - 1.0) > kTolerance) {
    r.fail(ErrorCode::invalid_value, r.path(key), "must be a unit vector (norm " + Reader::formatNumber(norm) + ")");
    return false;
  }
  axis = v;
  return true;
}

}  // namespace rams::proto::json::detail
