// The server logs through the host logger (rams/host/log.hpp): structured records, JSON lines by default
// (--log-format), the same module and formats as every other host program.
#pragma once
#include "rams/host/log.hpp"

namespace rams::server {

using host::log;
using host::LogLevel;
using host::nowNs;
using host::setLogFormat;
using host::setLogLevel;

}  // namespace rams::server
