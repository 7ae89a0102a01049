#include "rams/host/log.hpp"

#include <gtest/gtest.h>

namespace rams::host {
namespace {

// 2026-12-13T01:02:03.456Z
constexpr std::int64_t kT = 1'797'123'723'456'000'000;

TEST(HostLog, TextRecordIsOneLineWithEventMessageAndFields) {
  EXPECT_EQ(formatLogRecord(LogFormat::text, kT, LogLevel::warn, "device /dev/ttyACM0", "link down: eof", {}),
            "2026-12-13T01:02:03.456Z WARN device /dev/ttyACM0: link down: eof");
  EXPECT_EQ(formatLogRecord(LogFormat::text, kT, LogLevel::info, "shutdown", "", {{"signal", "SIGTERM"}, {"n", 3}}),
            "2026-12-13T01:02:03.456Z INFO shutdown: n=3 signal=SIGTERM");
  // A string with spaces is quoted, so key=value pairs stay apart.
  EXPECT_EQ(formatLogRecord(LogFormat::text, kT, LogLevel::error, "db", "", {{"why", "disk full"}}),
            "2026-12-13T01:02:03.456Z ERROR db: why=\"disk full\"");
  EXPECT_EQ(formatLogRecord(LogFormat::text, kT, LogLevel::debug, "tick", "", {}), "2026-12-13T01:02:03.456Z DEBUG tick");
}

TEST(HostLog, JsonRecordHasTimeLevelEventMessageAndFields) {
  const auto line = formatLogRecord(LogFormat::json, kT, LogLevel::info, "local_devices", "started",
                                    {{"devices", {"/dev/a"}}});
  const auto parsed = nlohmann::json::parse(line);
  EXPECT_EQ(parsed["t"], "2026-12-13T01:02:03.456Z");
  EXPECT_EQ(parsed["level"], "info");
  EXPECT_EQ(parsed["event"], "local_devices");
  EXPECT_EQ(parsed["msg"], "started");
  EXPECT_EQ(parsed["devices"], nlohmann::json({"/dev/a"}));
  EXPECT_EQ(line.find('\n'), std::string::npos);
  // Without a message there is no msg key (the server's records).
  EXPECT_FALSE(nlohmann::json::parse(formatLogRecord(LogFormat::json, kT, LogLevel::warn, "x", "", {})).contains("msg"));
}

TEST(HostLog, LevelAndFormatNames) {
  EXPECT_EQ(parseLogLevel("warn"), LogLevel::warn);
  EXPECT_EQ(parseLogLevel("warning"), std::nullopt);
  EXPECT_EQ(parseLogFormat("json"), LogFormat::json);
  EXPECT_EQ(parseLogFormat("xml"), std::nullopt);
  EXPECT_STREQ(logLevelName(LogLevel::error), "error");
  const auto before = logLevel();
  EXPECT_FALSE(setLogLevel(std::string_view("loud")));
  EXPECT_EQ(logLevel(), before);
  EXPECT_TRUE(setLogLevel(std::string_view("debug")));
  EXPECT_EQ(logLevel(), LogLevel::debug);
  setLogLevel(before);
}

}  // namespace
}  // namespace rams::host
