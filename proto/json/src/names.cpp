// Wire names of the enumerations and message types.
#include <array>
#include <string_view>
#include <utility>

#include "rams/proto/json/codec.hpp"

namespace rams::proto::json {
namespace {

template <class E, std::size_t N>
using NameTable = std::array<std::pair<E, const char*>, N>;

constexpr NameTable<ErrorCode, 16> kErrorCodes{{
    {ErrorCode::bad_json, "bad_json"},
    {ErrorCode::not_object, "not_object"},
    {ErrorCode::too_large, "too_large"},
    {ErrorCode::missing_field, "missing_field"},
    {ErrorCode::wrong_type, "wrong_type"},
    {ErrorCode::out_of_range, "out_of_range"},
    {ErrorCode::count_mismatch, "count_mismatch"},
    {ErrorCode::invalid_value, "invalid_value"},
    {ErrorCode::unknown_type, "unknown_type"},
    {ErrorCode::unsupported_version, "unsupported_version"},
    {ErrorCode::unauthorized, "unauthorized"},
    {ErrorCode::unknown_device, "unknown_device"},
    {ErrorCode::unknown_command, "unknown_command"},
    {ErrorCode::busy, "busy"},
    {ErrorCode::not_allowed, "not_allowed"},
    {ErrorCode::internal, "internal"},
}};
constexpr NameTable<LinkState, 2> kLinkStates{{{LinkState::up, "up"}, {LinkState::down, "down"}}};
constexpr NameTable<EventKind, 4> kEventKinds{{
    {EventKind::fault, "fault"},
    {EventKind::measurements_dropped, "measurements_dropped"},
    {EventKind::device_reset, "device_reset"},
    {EventKind::batches_lost, "batches_lost"},
}};
constexpr NameTable<CommandKind, 8> kCommandKinds{{
    {CommandKind::calibrate, "calibrate"},
    {CommandKind::cancel_calibration, "cancel_calibration"},
    {CommandKind::zero, "zero"},
    {CommandKind::set_config, "set_config"},
    {CommandKind::reboot, "reboot"},
    {CommandKind::set_axis, "set_axis"},
    {CommandKind::accept_calibration, "accept_calibration"},
    {CommandKind::discard_calibration, "discard_calibration"},
}};
constexpr NameTable<CalibrationState, 5> kCalibrationStates{{
    {CalibrationState::rejected, "rejected"},
    {CalibrationState::proposed, "proposed"},
    {CalibrationState::applied, "applied"},
    {CalibrationState::discarded, "discarded"},
    {CalibrationState::expired, "expired"},
}};
constexpr NameTable<ZeroAction, 2> kZeroActions{{
    {ZeroAction::kept, "kept"},
    {ZeroAction::set_at_first_position, "set_at_first_position"},
}};
constexpr NameTable<ZeroSource, 4> kZeroSources{{
    {ZeroSource::unknown, "unknown"},
    {ZeroSource::calibration, "calibration"},
    {ZeroSource::remote, "remote"},
    {ZeroSource::field_tool, "field_tool"},
}};
constexpr NameTable<CommandState, 4> kCommandStates{{
    {CommandState::acknowledged, "acknowledged"},
    {CommandState::done, "done"},
    {CommandState::failed, "failed"},
    {CommandState::timed_out, "timed_out"},
}};
constexpr NameTable<CommandPhase, 6> kCommandPhases{{
    {CommandPhase::pending, "pending"},
    {CommandPhase::sent, "sent"},
    {CommandPhase::acknowledged, "acknowledged"},
    {CommandPhase::done, "done"},
    {CommandPhase::failed, "failed"},
    {CommandPhase::timed_out, "timed_out"},
}};

template <class E, std::size_t N>
const char* lookupName(const NameTable<E, N>& table, E value) {
  for (const auto& [entry, text] : table) {
    if (entry == value) return text;
  }
  return "?";
}

template <class E, std::size_t N>
bool lookupValue(const NameTable<E, N>& table, std::string_view text, E& value) {
  for (const auto& [entry, entry_text] : table) {
    if (text == entry_text) {
      value = entry;
      return true;
    }
  }
  return false;
}

}  // namespace

const char* name(ErrorCode value) { return lookupName(kErrorCodes, value); }
const char* name(LinkState value) { return lookupName(kLinkStates, value); }
const char* name(EventKind value) { return lookupName(kEventKinds, value); }
const char* name(CommandKind value) { return lookupName(kCommandKinds, value); }
const char* name(CommandState value) { return lookupName(kCommandStates, value); }
const char* name(CommandPhase value) { return lookupName(kCommandPhases, value); }
const char* name(CalibrationState value) { return lookupName(kCalibrationStates, value); }
const char* name(ZeroAction value) { return lookupName(kZeroActions, value); }
const char* name(ZeroSource value) { return lookupName(kZeroSources, value); }
bool fromName(std::string_view text, ErrorCode& value) { return lookupValue(kErrorCodes, text, value); }
bool fromName(std::string_view text, LinkState& value) { return lookupValue(kLinkStates, text, value); }
bool fromName(std::string_view text, EventKind& value) { return lookupValue(kEventKinds, text, value); }
bool fromName(std::string_view text, CommandKind& value) { return lookupValue(kCommandKinds, text, value); }
bool fromName(std::string_view text, CommandState& value) { return lookupValue(kCommandStates, text, value); }
bool fromName(std::string_view text, CommandPhase& value) { return lookupValue(kCommandPhases, text, value); }
bool fromName(std::string_view text, CalibrationState& value) { return lookupValue(kCalibrationStates, text, value); }
bool fromName(std::string_view text, ZeroAction& value) { return lookupValue(kZeroActions, text, value); }
bool fromName(std::string_view text, ZeroSource& value) { return lookupValue(kZeroSources, text, value); }

std::string commandKindNames() {
  std::string out;
  for (const auto& [kind, text] : kCommandKinds) out += (out.empty() ? "" : ", ") + std::string(text);
  return out;
}

const char* typeName(const Message& message) {
  return std::visit([](const auto& m) { return MessageTraits<std::decay_t<decltype(m)>>::type; }, message);
}

void MeasurementColumns::reserve(std::size_t n) {
  t_ns.reserve(n);
  angle_rad.reserve(n);
  sigma_rad.reserve(n);
  stationary.reserve(n);
  bias_radps.reserve(n);
  status.reserve(n);
}

void MeasurementColumns::clear() {
  t_ns.clear();
  angle_rad.clear();
  sigma_rad.clear();
  stationary.clear();
  bias_radps.clear();
  status.clear();
}

void MeasurementColumns::push(std::int64_t t, double angle, double sigma, bool is_stationary, double bias,
                              std::uint16_t bits) {
  t_ns.push_back(t);
  angle_rad.push_back(angle);
  sigma_rad.push_back(sigma);
  stationary.push_back(is_stationary ? 1 : 0);
  bias_radps.push_back(bias);
  status.push_back(bits);
}

}  // namespace rams::proto::json
