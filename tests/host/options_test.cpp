#include "rams/host/options.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

namespace rams::host {
namespace {

struct Settings {
  std::string name = "default";
  unsigned count = 5;
  double rate = 1;
  bool enabled = false;
  std::chrono::milliseconds timeout{100};
  std::vector<std::string> devices;
};

class Table {
 public:
  explicit Table(ConfigFileFormat format = ConfigFileFormat::key_value) : table("usage: test\n\n", "\nend\n", 20) {
    table.configFile(format, "read FILE")
        .text("name", "NAME", &settings.name, "a name", [](const std::string& value) -> Result<void> {
          if (value.empty()) return Error{"empty"};
          return {};
        })
        .number("count", "N", &settings.count, 1u, 10u, "how many")
        .number("rate", "HZ", &settings.rate, 0.1, 100.0, "how fast")
        .boolean("enabled", "[BOOL]", &settings.enabled, "on or off", true)
        .milliseconds("timeout", &settings.timeout, 1, 1000, "how long")
        .list("device", "PATH", &settings.devices, "repeatable")
        .logging(LogFormat::json);
  }
  Result<bool> parse(std::vector<std::string> arguments) { return table.parse(arguments); }

  Settings settings;
  OptionTable table;
};

std::filesystem::path writeFile(const std::string& name, const std::string& text) {
  const auto path = std::filesystem::temp_directory_path() / (name + "-" + std::to_string(::getpid()));
  std::ofstream(path) << text;
  return path;
}

TEST(HostOptions, FlagsInBothFormsLastOneWinsListsCollect) {
  Table t;
  const auto parsed = t.parse({"--name=a", "--count", "3", "--name", "b", "--device", "x", "--device=y",
                               "--timeout", "250", "--rate=2.5"});
  ASSERT_TRUE(parsed) << parsed.error();
  EXPECT_FALSE(*parsed);
  EXPECT_EQ(t.settings.name, "b");
  EXPECT_EQ(t.settings.count, 3u);
  EXPECT_EQ(t.settings.rate, 2.5);
  EXPECT_EQ(t.settings.timeout, std::chrono::milliseconds(250));
  EXPECT_EQ(t.settings.devices, (std::vector<std::string>{"x", "y"}));
}

TEST(HostOptions, SwitchAloneOrWithValue) {
  Table alone;
  ASSERT_TRUE(alone.parse({"--enabled", "--count", "2"}));
  EXPECT_TRUE(alone.settings.enabled);
  EXPECT_EQ(alone.settings.count, 2u);
  Table off;
  ASSERT_TRUE(off.parse({"--enabled", "false"}));
  EXPECT_FALSE(off.settings.enabled);
}

TEST(HostOptions, KeyValueFileUnderFlags) {
  const auto path = writeFile("rams-options", "# comment\nname = from-file  # trailing\ncount=7\ndevice = f1\n"
                                              "device=f2\nlog-format = text\n");
  Table t;
  const auto parsed = t.parse({"--config", path.string(), "--count", "9", "--device", "flag"});
  std::filesystem::remove(path);
  ASSERT_TRUE(parsed) << parsed.error();
  EXPECT_EQ(t.settings.name, "from-file");
  EXPECT_EQ(t.settings.count, 9u);  // flags override the file
  EXPECT_EQ(t.settings.devices, (std::vector<std::string>{"flag", "f1", "f2"}));
  EXPECT_EQ(t.table.logFormat(), LogFormat::text);
}

TEST(HostOptions, JsonFileWithListsAndBooleans) {
  const auto path = writeFile("rams-options-json", R"({"name": "j", "count": 4, "enabled": true, "device": ["a", "b"]})");
  Table t(ConfigFileFormat::json);
  const auto parsed = t.parse({"--config=" + path.string()});
  std::filesystem::remove(path);
  ASSERT_TRUE(parsed) << parsed.error();
  EXPECT_EQ(t.settings.name, "j");
  EXPECT_EQ(t.settings.count, 4u);
  EXPECT_TRUE(t.settings.enabled);
  EXPECT_EQ(t.settings.devices, (std::vector<std::string>{"a", "b"}));
}

TEST(HostOptions, ErrorsNameTheOption) {
  const auto error = [](std::vector<std::string> arguments) {
    Table t;
    const auto parsed = t.parse(std::move(arguments));
    return parsed ? std::string("(no error)") : parsed.error();
  };
  EXPECT_EQ(error({"--count", "11"}), "option '--count': expected an integer in 1..10, got '11'");
  EXPECT_EQ(error({"--count", "-1"}), "option '--count': expected an integer in 1..10, got '-1'");
  EXPECT_EQ(error({"--rate", "fast"}), "option '--rate': expected a number in 0.1..100, got 'fast'");
  EXPECT_EQ(error({"--timeout", "0"}), "option '--timeout': milliseconds in 1..1000, got '0'");
  EXPECT_EQ(error({"--name", ""}), "option '--name': empty");
  EXPECT_EQ(error({"--enabled=maybe"}), "option '--enabled': expected true or false, got 'maybe'");
  EXPECT_EQ(error({"--log-format", "xml"}), "option '--log-format': expected text or json, got 'xml'");
  EXPECT_EQ(error({"--colour", "red"}), "unknown option '--colour' (see --help)");
  EXPECT_EQ(error({"--coun", "2"}), "unknown option '--coun' (see --help)");  // no abbreviations
  EXPECT_EQ(error({"--count"}), "option '--count' needs a value (see --help)");
  EXPECT_EQ(error({"stray"}), "unexpected argument 'stray' (options start with --; see --help)");
  EXPECT_EQ(error({"--config", "/nonexistent/rams.conf"}), "config file '/nonexistent/rams.conf' cannot be read");
  const auto path = writeFile("rams-options-bad", "bogus = 1\n");
  EXPECT_EQ(error({"--config", path.string()}), "config file '" + path.string() + "': unknown option 'bogus'");
  std::filesystem::remove(path);
}

TEST(HostOptions, HelpListsEveryOptionOnceAndStopsParsing) {
  Table t;
  const auto parsed = t.parse({"--count", "99", "--help"});
  ASSERT_TRUE(parsed);
  EXPECT_TRUE(*parsed);
  EXPECT_EQ(t.settings.count, 5u);  // nothing stored
  const std::string help = t.table.help();
  EXPECT_EQ(help.rfind("usage: test\n\n", 0), 0u);
  for (const char* line : {"  --config FILE     read FILE\n",
                           "  --count N         how many\n",
                           "  --enabled [BOOL]  on or off\n",
                           "  --timeout MS      how long\n",
                           "  --log-level LEVEL  debug, info, warn, error (default info)\n",
                           "  --help            this text\n"})
    EXPECT_NE(help.find(line), std::string::npos) << line << "\nin\n" << help;
  EXPECT_NE(help.find("(default json)"), std::string::npos);
  EXPECT_EQ(help.substr(help.size() - 5), "\nend\n");
}

TEST(HostOptions, LoggingOptionsReachTheLogger) {
  Table t;
  ASSERT_TRUE(t.parse({"--log-level", "error", "--log-format", "text"}));
  EXPECT_EQ(t.table.logLevel(), LogLevel::error);
  const auto level = logLevel();
  const auto format = logFormat();
  t.table.applyLogging();
  EXPECT_EQ(logLevel(), LogLevel::error);
  EXPECT_EQ(logFormat(), LogFormat::text);
  setLogLevel(level);
  setLogFormat(format);
}

}  // namespace
}  // namespace rams::host
