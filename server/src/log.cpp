#include "rams/server/log.hpp"

#include <atomic>
#include <chrono>
#include <cstdio>
#include <ctime>

namespace rams::server {

namespace {
std::atomic<int> g_level{static_cast<int>(LogLevel::info)};
const char* levelName(LogLevel level) {
  switch (level) {
    case LogLevel::debug: return "debug";
    case LogLevel::info: return "info";
    case LogLevel::warn: return "warn";
    case LogLevel::error: return "error";
  }
  return "info";
}
}  // namespace

void setLogLevel(const std::string& level) {
  if (level == "debug") g_level = 0;
  else if (level == "warn") g_level = 2;
  else if (level == "error") g_level = 3;
  else g_level = 1;
}

int64_t nowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

void log(LogLevel level, const std::string& event, nlohmann::json fields) {
  if (static_cast<int>(level) < g_level.load()) return;
  const int64_t now = nowNs();
  const std::time_t seconds = static_cast<std::time_t>(now / 1'000'000'000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char stamp[80];
  std::snprintf(stamp, sizeof stamp, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", utc.tm_year + 1900, utc.tm_mon + 1,
                utc.tm_mday, utc.tm_hour, utc.tm_min, utc.tm_sec, static_cast<int>(now / 1'000'000 % 1000));
  nlohmann::json line{{"t", stamp}, {"level", levelName(level)}, {"event", event}};
  if (fields.is_object()) line.update(fields);
  const std::string text = line.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::fwrite(text.data(), 1, text.size(), stderr);
}

}  // namespace rams::server
