#pragma once
// One-line operator logs on stderr: "2026-12-13T01:02:03.456Z LEVEL component: text".
#include <string_view>

namespace rams::gateway {

enum class LogLevel { debug, info, warning, error };

void setLogLevel(LogLevel minimum);
void log(LogLevel level, std::string_view component, std::string_view text);

inline void logInfo(std::string_view component, std::string_view text) { log(LogLevel::info, component, text); }
inline void logWarning(std::string_view component, std::string_view text) { log(LogLevel::warning, component, text); }
inline void logError(std::string_view component, std::string_view text) { log(LogLevel::error, component, text); }

/// UTC now, nanoseconds since 1970.
long long utcNowNs();

}  // namespace rams::gateway
