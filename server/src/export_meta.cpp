#include "export_meta.hpp"

#include <ctime>

#include "limits.hpp"
#include "rams/server/store.hpp"
#include "rest_json.hpp"
#include "storage.hpp"

namespace rams::server {

using nlohmann::json;

std::string isoUtc(int64_t t_ns) {
  const int64_t seconds = t_ns >= 0 ? t_ns / 1'000'000'000 : (t_ns - 999'999'999) / 1'000'000'000;
  const int64_t fraction = t_ns - seconds * 1'000'000'000;
  const std::time_t time = static_cast<std::time_t>(seconds);
  std::tm utc{};
  gmtime_r(&time, &utc);
  char text[48];
  const size_t n = std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", &utc);
  char tail[16];
  std::snprintf(tail, sizeof tail, ".%09lldZ", static_cast<long long>(fraction));
  return std::string(text, n) + tail;
}

json exportMetadata(Store& db, const std::optional<TestRow>& test, const std::vector<ExportSurface>& surfaces,
                    int64_t from_ns, int64_t to_ns) {
  json out{{"from_ns", from_ns}, {"to_ns", to_ns}, {"from_utc", isoUtc(from_ns)}, {"to_utc", isoUtc(to_ns)},
           {"test", test ? rest::toJson(*test) : json()},
           {"columns",
            {{"device", "serial"}, {"t_ns", "UTC, ns since 1970"}, {"angle_rad", "rad"}, {"angle_deg", "deg"},
             {"sigma_rad", "1-sigma, rad"}, {"stationary", "0/1"}, {"bias_radps", "gyro bias, rad/s"},
             {"status", "AngleStatus bits (proto/README.md)"}, {"time_utc", "ISO-8601 UTC"},
             {"surface", "the test's or the device's name"}}},
           {"surfaces", json::array()}};
  const std::optional<int64_t> test_id = test ? std::optional<int64_t>(test->id) : std::nullopt;
  for (const auto& s : surfaces) {
    const auto device = db.device(s.serial).value_or(DeviceRow{});
    const json& info = device.info;
    const json limits = rest::toJson(db.effectiveLimits(s.serial, test_id));
    out["surfaces"].push_back({{"device", s.serial},
                               {"surface", s.surface},
                               {"axis", info.value("axis", json())},
                               {"calibration", info.value("calibration", json())},
                               {"zero", device.zero},
                               {"positive_direction", device.positive_direction},
                               {"invert", device.invert},
                               {"limits", limits["limits"]},
                               {"limits_scope", limits["scope"]}});
  }
  return out;
}

}  // namespace rams::server
