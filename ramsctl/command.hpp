#pragma once
// A ramsctl subcommand: one file per subcommand (replay_command.cpp, simulate_command.cpp, ...), all listed in
// the table in main.cpp. Exit status: 0 success, 2 bad usage or bad input, 1 anything else.
#include <span>
#include <string_view>

namespace rams::ramsctl {

inline constexpr int exit_ok = 0;
inline constexpr int exit_failure = 1;
inline constexpr int exit_bad_input = 2;

struct Command {
  const char* name;     // as typed after `ramsctl`
  const char* summary;  // one line for `ramsctl --help`
  int (*run)(std::span<const std::string_view> arguments);  // arguments after the subcommand name
};

int runReplay(std::span<const std::string_view> arguments);
int runSimulate(std::span<const std::string_view> arguments);
// Field commands over USB (field_commands.cpp).
int runMonitor(std::span<const std::string_view> arguments);
int runCalibrate(std::span<const std::string_view> arguments);
int runZero(std::span<const std::string_view> arguments);
int runInvert(std::span<const std::string_view> arguments);
int runInfo(std::span<const std::string_view> arguments);
int runRecord(std::span<const std::string_view> arguments);

}  // namespace rams::ramsctl
