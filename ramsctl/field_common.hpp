#pragma once
// What every ramsctl field command (a device on a port) shares: argument parsing, messages, opening the device.
#include <chrono>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "command.hpp"
#include "device_session.hpp"
#include "options.hpp"

namespace rams::ramsctl {

inline constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;
inline constexpr auto kCommandTimeout = std::chrono::seconds(3);

// Prints "ramsctl <command>: <message>" to stderr and returns status.
int fail(const std::string& command, const std::string& message, int status = exit_failure);

// `ramsctl <name> <port> [options]`: the port first, then options. Prints help and returns exit_ok when asked.
struct FieldArguments {
  std::string port;
  std::optional<Options> options;
  std::optional<int> exit_now;
};
FieldArguments parseField(const char* name, const char* help, std::span<const std::string_view> arguments,
                          std::span<const OptionSpec> specs);

// A number of seconds >= 0 from an option, or the default; nullopt (and a message) when malformed.
std::optional<double> seconds(const char* command, const Options& options, const char* name, double fallback);
std::chrono::milliseconds millis(double s);
std::string vectorText(const std::array<float, 3>& v, int decimals);
// Opens the device: exit_ok, or the error status after printing why not.
int openOrFail(const char* command, DeviceSession& session, double timeout_s);

}  // namespace rams::ramsctl
