// Writes the code <-> name tables of rams/proto/code_names.hpp as one JSON file (argv[1]), for the dashboard:
// web/CMakeLists.txt runs this at build time into web/src/generated/names.json, which web/src/format.js imports,
// so the web names every code and bit from the same table as the gateway, ramsctl and the device.
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "rams/proto/code_names.hpp"

namespace {

template <std::size_t N>
nlohmann::json codes(const rams::proto::CodeEntry (&table)[N]) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& entry : table) {
    nlohmann::json one{{"code", entry.code}, {"name", entry.name}, {"text", entry.text}};
    if (*entry.advice != '\0') one["advice"] = entry.advice;
    out.push_back(std::move(one));
  }
  return out;
}

template <std::size_t N>
nlohmann::json bits(const rams::proto::BitEntry (&table)[N]) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& entry : table) out.push_back({{"bit", entry.bit}, {"name", entry.name}, {"text", entry.text}});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: rams-names-json OUTPUT.json\n");
    return 2;
  }
  namespace p = rams::proto;
  const nlohmann::json names{
      {"calibration_rejections", codes(p::kCalibrationRejections)},
      {"result_codes", codes(p::kResultCodes)},
      {"fault_codes", codes(p::kFaultCodes)},
      {"calibration_warnings", bits(p::kCalibrationWarnings)},
      {"status_bits", bits(p::kMeasurementStatusBits)},
  };
  std::ofstream file(argv[1], std::ios::trunc);
  file << names.dump(2) << '\n';
  file.close();
  if (!file) {
    std::fprintf(stderr, "rams-names-json: cannot write %s\n", argv[1]);
    return 1;
  }
  return 0;
}
