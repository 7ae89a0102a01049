#pragma once
// The one logger of every host program (rams-gateway, rams-server, ramsctl): one line per record on stderr, in
// one of two formats chosen with --log-format (rams/host/options.hpp):
//   text  "2026-12-13T01:02:03.456Z INFO event: message key=value ..."
//   json  {"t":"2026-12-13T01:02:03.456Z","level":"info","event":"...","msg":"...",...fields}
// A record is a level, an event (what happened, or the component that says so), and a message and/or fields.
// Thread-safe: each record is written with one call.
#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string_view>

namespace rams::host {

enum class LogLevel { debug = 0, info = 1, warn = 2, error = 3 };
enum class LogFormat { text, json };

void setLogLevel(LogLevel minimum);
/// "debug", "info", "warn" or "error"; false (level unchanged) for anything else.
bool setLogLevel(std::string_view name);
void setLogFormat(LogFormat format);
LogLevel logLevel();
LogFormat logFormat();

std::optional<LogLevel> parseLogLevel(std::string_view name);
std::optional<LogFormat> parseLogFormat(std::string_view name);
const char* logLevelName(LogLevel level);  ///< "debug", "info", "warn" or "error"

/// A structured record: fields is a JSON object (text format: key=value after the event).
void log(LogLevel level, std::string_view event, const nlohmann::json& fields = nlohmann::json::object());
/// A sentence for an operator, from a component ("uplink", "device /dev/ttyACM0").
void logMessage(LogLevel level, std::string_view event, std::string_view message);

inline void logDebug(std::string_view event, std::string_view text) { logMessage(LogLevel::debug, event, text); }
inline void logInfo(std::string_view event, std::string_view text) { logMessage(LogLevel::info, event, text); }
inline void logWarning(std::string_view event, std::string_view text) { logMessage(LogLevel::warn, event, text); }
inline void logError(std::string_view event, std::string_view text) { logMessage(LogLevel::error, event, text); }

/// The record as it would be written (without the newline), at UTC time t_ns: for the tests.
std::string formatLogRecord(LogFormat format, std::int64_t t_ns, LogLevel level, std::string_view event,
                            std::string_view message, const nlohmann::json& fields);

/// UTC now, nanoseconds since 1970.
std::int64_t nowNs();

}  // namespace rams::host
