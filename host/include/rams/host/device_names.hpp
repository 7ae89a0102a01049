#pragma once
// Names of the device's binary codes as they appear in JSON messages, logs and ramsctl output: proto's names
// (codeName), with the fallbacks these messages use for codes a newer device may send.
#include <cstdint>

#include "rams/proto/device_messages.hpp"

namespace rams::host {

inline const char* resultName(std::uint8_t code) {
  const char* name = proto::codeName(static_cast<proto::ResultCode>(code));
  return name ? name : "device_error";
}

inline const char* rejectionName(proto::CalibrationRejectionCode code) {
  const char* name = proto::codeName(code);
  return name ? name : "unknown";
}

inline const char* faultName(proto::FaultCode code) {
  const char* name = proto::codeName(code);
  return name ? name : "unknown";
}

}  // namespace rams::host
