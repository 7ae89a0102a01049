// What an exported CSV needs beside its rows so that an engineer can hand it on: times in ISO-8601 UTC and the
// metadata (test, surfaces, axis, zero, limits) as the CSV's JSON sidecar.
#pragma once
#include <nlohmann/json.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storage.hpp"

namespace rams::server {

/// "2026-12-17T21:03:04.123456789Z": nanoseconds kept, so that two rows never read the same time.
std::string isoUtc(int64_t t_ns);

struct ExportSurface {
  std::string serial;
  std::string surface;  // the test's name for it, else the device's name, else the serial
};

/// The sidecar: {"test": {...}|null, "from_ns", "to_ns", "from_utc", "to_utc", "columns": {...},
/// "surfaces": [{device, surface, axis, zero, positive_direction, invert, calibration, limits, limits_scope}]}.
nlohmann::json exportMetadata(Store& db, const std::optional<TestRow>& test,
                              const std::vector<ExportSurface>& surfaces, int64_t from_ns, int64_t to_ns);

}  // namespace rams::server
