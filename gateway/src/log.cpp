#include "rams/gateway/log.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>

namespace rams::gateway {

namespace {
LogLevel minimum_level = LogLevel::info;

const char* levelName(LogLevel level) {
  switch (level) {
    case LogLevel::debug: return "DEBUG";
    case LogLevel::info: return "INFO";
    case LogLevel::warning: return "WARN";
    case LogLevel::error: return "ERROR";
  }
  return "?";
}
}  // namespace

void setLogLevel(LogLevel minimum) { minimum_level = minimum; }

long long utcNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

void log(LogLevel level, std::string_view component, std::string_view text) {
  if (level < minimum_level) return;
  const long long now = utcNowNs();
  const std::time_t seconds = static_cast<std::time_t>(now / 1'000'000'000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%S", &utc);
  std::fprintf(stderr, "%s.%03dZ %s %.*s: %.*s\n", stamp, static_cast<int>(now / 1'000'000 % 1000), levelName(level),
               static_cast<int>(component.size()), component.data(), static_cast<int>(text.size()), text.data());
}

}  // namespace rams::gateway
