#pragma once
// rams-gateway's options: a KEY=VALUE file (--config FILE; '#' starts a comment) and the same keys as flags
// (--key=value or --key value); flags override the file, `device` may repeat (rams/host/options.hpp). Every
// key is documented in optionHelp(), which --help prints.
#include <string>

#include "rams/host/gateway_config.hpp"
#include "rams/host/result.hpp"

namespace rams::gateway {

struct ParsedOptions {
  bool help = false;  ///< --help or -h: print optionHelp(), nothing else was parsed
  host::GatewayConfig config;
};

/// Parses argv (argv[0] skipped) and sets the logger (--log-level, --log-format). The error names the option.
host::Result<ParsedOptions> parseOptions(int argc, const char* const* argv);
std::string optionHelp();

}  // namespace rams::gateway
