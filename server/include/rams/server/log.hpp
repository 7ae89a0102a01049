// Structured logs: one JSON object per line on stderr, {"t": UTC ISO time, "level", "event", ...fields}.
#pragma once
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace rams::server {

enum class LogLevel { debug = 0, info = 1, warn = 2, error = 3 };
void setLogLevel(const std::string& level);
void log(LogLevel level, const std::string& event, nlohmann::json fields = nlohmann::json::object());

int64_t nowNs();  // UTC nanoseconds

}  // namespace rams::server
