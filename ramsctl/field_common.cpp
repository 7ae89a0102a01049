#include "field_common.hpp"

#include <cstdio>
#include <vector>

#include "rams/host/log.hpp"

namespace rams::ramsctl {

int fail(const std::string& command, const std::string& message, int status) {
  std::fprintf(stderr, "ramsctl %s: %s\n", command.c_str(), message.c_str());
  return status;
}

namespace {
// Every field command's logging options (the device link logs), as in every host program (rams/host/log.hpp).
constexpr const char* kLogHelp =
    "  --log-level LEVEL   debug, info, warn, error (default warn: the link logs only when something goes wrong)\n"
    "  --log-format FORMAT text or json lines on stderr (default text)\n";

void printHelp(const char* help) {
  std::fputs(help, stdout);
  std::fputs(kLogHelp, stdout);
}

// Sets the logger from --log-level/--log-format; an error sentence, or empty.
std::string applyLogOptions(const Options& options) {
  host::setLogLevel(host::LogLevel::warn);
  if (const auto level = options.value("log-level")) {
    const auto parsed = host::parseLogLevel(*level);
    if (!parsed) return "option '--log-level': expected debug, info, warn or error, got '" + std::string(*level) + "'";
    host::setLogLevel(*parsed);
  }
  if (const auto format = options.value("log-format")) {
    const auto parsed = host::parseLogFormat(*format);
    if (!parsed) return "option '--log-format': expected text or json, got '" + std::string(*format) + "'";
    host::setLogFormat(*parsed);
  }
  return {};
}
}  // namespace

FieldArguments parseField(const char* name, const char* help, std::span<const std::string_view> arguments,
                          std::span<const OptionSpec> command_specs) {
  FieldArguments parsed;
  if (!arguments.empty() && (arguments[0] == "--help" || arguments[0] == "-h")) {
    printHelp(help);
    parsed.exit_now = exit_ok;
    return parsed;
  }
  std::vector<OptionSpec> specs(command_specs.begin(), command_specs.end());
  specs.push_back({"log-level", true});
  specs.push_back({"log-format", true});
  if (arguments.empty() || arguments[0].substr(0, 2) == "--") {
    parsed.exit_now = fail(name, std::string("the device port comes first, e.g. ramsctl ") + name +
                                     " /dev/ttyACM0 (see ramsctl " + name + " --help)", exit_bad_input);
    return parsed;
  }
  parsed.port = std::string(arguments[0]);
  parsed.options.emplace(arguments.subspan(1), specs);
  if (!parsed.options->ok()) {
    parsed.exit_now = fail(name, parsed.options->error() + " (see ramsctl " + name + " --help)", exit_bad_input);
  } else if (parsed.options->has("help")) {
    printHelp(help);
    parsed.exit_now = exit_ok;
  } else if (const std::string error = applyLogOptions(*parsed.options); !error.empty()) {
    parsed.exit_now = fail(name, error + " (see ramsctl " + name + " --help)", exit_bad_input);
  }
  return parsed;
}

std::optional<double> seconds(const char* command, const Options& options, const char* name, double fallback) {
  const auto text = options.value(name);
  if (!text) return fallback;
  const auto value = parseNumber(*text);
  if (!value || *value < 0) {
    fail(command, std::string("--") + name + " needs a number of seconds >= 0", exit_bad_input);
    return std::nullopt;
  }
  return *value;
}

std::chrono::milliseconds millis(double s) { return std::chrono::milliseconds(static_cast<long long>(s * 1000)); }

std::string vectorText(const std::array<float, 3>& v, int decimals) {
  char buffer[96];
  std::snprintf(buffer, sizeof buffer, "[%.*f, %.*f, %.*f]", decimals, v[0], decimals, v[1], decimals, v[2]);
  return buffer;
}

int openOrFail(const char* command, DeviceSession& session, double timeout_s) {
  const auto opened = session.open(millis(timeout_s));
  return opened ? exit_ok : fail(command, opened.error());
}

}  // namespace rams::ramsctl
