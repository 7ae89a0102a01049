// ramsctl: the RAMS command-line tool. Subcommands live in their own files and are listed here.
#include <cstdio>
#include <string_view>
#include <vector>

#include "command.hpp"

namespace rams::ramsctl {
namespace {

constexpr Command commands[] = {
    {"replay", "estimate the rotation angle from a recorded raw IMU CSV file", &runReplay},
    {"simulate", "write a simulated raw IMU CSV file (with the true angle) to try replay on", &runSimulate},
    {"monitor", "live angle (degrees), stationary flag and status of a device on a port", &runMonitor},
    {"calibrate", "guided hinge-axis calibration (Algorithm A1) of a device on a port", &runCalibrate},
    {"zero", "make the current position the angle zero of a device on a port", &runZero},
    {"invert", "flip which way the angle of a device on a port is positive", &runInvert},
    {"info", "what a device on a port says about itself (serial, firmware, axis)", &runInfo},
    {"record", "record a device's measurements (and raw IMU data) to CSV in the replay format", &runRecord},
};

void printHelp(std::FILE* out) {
  std::fputs("usage: ramsctl <command> [options]   (ramsctl <command> --help for its options)\n\ncommands:\n", out);
  for (const auto& command : commands) std::fprintf(out, "  %-10s %s\n", command.name, command.summary);
}

}  // namespace
}  // namespace rams::ramsctl

int main(int argc, char** argv) {
  using namespace rams::ramsctl;
  const std::vector<std::string_view> arguments(argv + 1, argv + argc);
  if (arguments.empty() || arguments[0] == "--help" || arguments[0] == "-h" || arguments[0] == "help") {
    printHelp(arguments.empty() ? stderr : stdout);
    return arguments.empty() ? exit_bad_input : exit_ok;
  }
  for (const auto& command : commands) {
    if (arguments[0] == command.name) return command.run(std::span(arguments).subspan(1));
  }
  std::fprintf(stderr, "ramsctl: unknown command '%.*s'\n\n", static_cast<int>(arguments[0].size()),
               arguments[0].data());
  printHelp(stderr);
  return exit_bad_input;
}
