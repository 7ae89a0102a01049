#pragma once
// Parser and serializer of the framed JSON protocol. Nothing here throws: hostile text gives a ParseError.
#include <string>
#include <string_view>
#include <variant>

#include "rams/proto/json/messages.hpp"

namespace rams::proto::json {

// Why a text was rejected. "field" is the JSON path of the offending field ("" for the whole message),
// "message" a sentence naming it, e.g. "angle_rad[3]: number is not finite".
struct ParseError {
  ErrorCode code = ErrorCode::bad_json;
  std::string field;
  std::string message;
  std::string type;  // the message's "type" if it could be read, else ""
  bool operator==(const ParseError&) const = default;
};

using ParseResult = std::variant<ParseError, Message>;

// Parses one WebSocket text message. Unknown fields are ignored. A "v" newer than kProtocolVersion is
// rejected with unsupported_version, except in gateway_hello, whose layout is frozen so that a newer
// gateway can still negotiate (it carries min_version/max_version).
ParseResult parseMessage(std::string_view text, const Limits& limits = {}) noexcept;

// The typed arguments of a command of `kind` (command_args.hpp) from its `args` object (null = {}), checked
// against the ranges of rams/proto/command_limits.hpp. The error's field is "args.<name>" (or "args") and its
// message states the limit, e.g. "args.min_position_separation_rad: must be > 0 and <= 3.14159265 rad".
std::variant<ParseError, CommandArgs> parseCommandArgs(CommandKind kind, const nlohmann::json& args);

// Canonical JSON text (fixed key order, no spaces, shortest round-trip numbers), "v" = kProtocolVersion.
// Non-finite doubles are written as null, which every receiver rejects: do not send them.
std::string serialize(const Message& message);
template <class T>
  requires requires { MessageTraits<T>::type; }
std::string serialize(const T& message) {
  return serialize(Message{message});
}
// Appends to out (no allocation once out has capacity): the fast path for batches at 1 kHz x 64 devices.
void serializeTo(std::string& out, const Message& message);
void serializeTo(std::string& out, const MeasurementBatch& batch);
// A live message assembled from entries serialized once each (the server shares an entry among the browsers of
// one live rate, whatever else each of them is subscribed to): serializeTo(entry, batch) writes one element of
// live.batches, serializeLiveTo wraps such elements, in order, into the live message.
void serializeTo(std::string& out, const LiveBatch& batch);
void serializeLiveTo(std::string& out, const std::vector<const std::string*>& entries);

// The wire error a receiver sends back for a rejected text.
Error toError(const ParseError& error);

// "type" string of a message held in the variant.
const char* typeName(const Message& message);

// Enumeration <-> wire names. fromName returns false for an unknown name.
const char* name(ErrorCode value);
const char* name(LinkState value);
const char* name(EventKind value);
const char* name(CommandKind value);
const char* name(CommandState value);
const char* name(CommandPhase value);
const char* name(CalibrationState value);
const char* name(ZeroAction value);
const char* name(ZeroSource value);
bool fromName(std::string_view text, ErrorCode& value);
bool fromName(std::string_view text, LinkState& value);
bool fromName(std::string_view text, EventKind& value);
bool fromName(std::string_view text, CommandKind& value);
bool fromName(std::string_view text, CommandState& value);
bool fromName(std::string_view text, CommandPhase& value);
bool fromName(std::string_view text, CalibrationState& value);
bool fromName(std::string_view text, ZeroAction& value);
bool fromName(std::string_view text, ZeroSource& value);
// Every command kind's name, comma separated, for error messages that list what is allowed.
std::string commandKindNames();

}  // namespace rams::proto::json
