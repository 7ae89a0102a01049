#include "rams/host/log.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>

namespace rams::host {

namespace {
std::atomic<LogLevel> g_level{LogLevel::info};
std::atomic<LogFormat> g_format{LogFormat::text};

constexpr const char* kLevelNames[] = {"debug", "info", "warn", "error"};
constexpr const char* kLevelLabels[] = {"DEBUG", "INFO", "WARN", "ERROR"};  // text format

std::string utcStamp(std::int64_t t_ns) {
  const std::time_t seconds = static_cast<std::time_t>(t_ns / 1'000'000'000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char stamp[80];
  std::snprintf(stamp, sizeof stamp, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", utc.tm_year + 1900, utc.tm_mon + 1,
                utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec, static_cast<int>(t_ns / 1'000'000 % 1000));
  return stamp;
}

std::string dumpJson(const nlohmann::json& value) {
  return value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

// key=value; a string value as it is unless it has spaces, quotes or '=' (then JSON-quoted), others as JSON.
void appendField(std::string& out, const std::string& key, const nlohmann::json& value) {
  out += ' ';
  out += key;
  out += '=';
  if (value.is_string()) {
    const auto& text = value.get_ref<const std::string&>();
    const bool plain = !text.empty() && text.find_first_of(" \t\"=\n") == std::string::npos;
    out += plain ? text : dumpJson(value);
  } else {
    out += dumpJson(value);
  }
}

void write(LogLevel level, std::string_view event, std::string_view message, const nlohmann::json& fields) {
  if (level < g_level.load(std::memory_order_relaxed)) return;
  const std::string line = formatLogRecord(g_format.load(std::memory_order_relaxed), nowNs(), level, event,
                                           message, fields) + "\n";
  std::fwrite(line.data(), 1, line.size(), stderr);
}
}  // namespace

void setLogLevel(LogLevel minimum) { g_level = minimum; }
bool setLogLevel(std::string_view name) {
  const auto level = parseLogLevel(name);
  if (level) g_level = *level;
  return level.has_value();
}
void setLogFormat(LogFormat format) { g_format = format; }
LogLevel logLevel() { return g_level; }
LogFormat logFormat() { return g_format; }

std::optional<LogLevel> parseLogLevel(std::string_view name) {
  for (int i = 0; i < 4; ++i)
    if (name == kLevelNames[i]) return static_cast<LogLevel>(i);
  return std::nullopt;
}

const char* logLevelName(LogLevel level) { return kLevelNames[static_cast<std::size_t>(level)]; }

std::optional<LogFormat> parseLogFormat(std::string_view name) {
  if (name == "text") return LogFormat::text;
  if (name == "json") return LogFormat::json;
  return std::nullopt;
}

std::int64_t nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::string formatLogRecord(LogFormat format, std::int64_t t_ns, LogLevel level, std::string_view event,
                            std::string_view message, const nlohmann::json& fields) {
  const auto index = static_cast<std::size_t>(level);
  if (format == LogFormat::json) {
    nlohmann::json line{{"t", utcStamp(t_ns)}, {"level", kLevelNames[index]}, {"event", event}};
    if (!message.empty()) line["msg"] = message;
    if (fields.is_object()) line.update(fields);
    return dumpJson(line);
  }
  std::string line = utcStamp(t_ns) + " " + kLevelLabels[index] + " " + std::string(event);
  if (!message.empty() || (fields.is_object() && !fields.empty())) line += ':';
  if (!message.empty()) {
    line += ' ';
    line += message;
  }
  if (fields.is_object())
    for (const auto& [key, value] : fields.items()) appendField(line, key, value);
  return line;
}

void log(LogLevel level, std::string_view event, const nlohmann::json& fields) { write(level, event, {}, fields); }

void logMessage(LogLevel level, std::string_view event, std::string_view message) {
  write(level, event, message, nlohmann::json::object());
}

}  // namespace rams::host
