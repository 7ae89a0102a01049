#include "rams/proto/json/interest.hpp"

#include <algorithm>

#include "rams/proto/json/names.hpp"

namespace rams::proto::json {

bool Interest::wants(std::string_view serial) const {
  return all || std::binary_search(devices.begin(), devices.end(), serial);
}

std::string serializeInterest(const Interest& interest) {
  if (interest.all) return "*";
  std::string out;
  for (const auto& device : interest.devices) {
    if (!out.empty()) out += ' ';
    out += device;
  }
  return out;
}

std::variant<ParseError, Interest> parseInterest(std::string_view text) noexcept {
  const auto fail = [](ErrorCode code, const char* part, const std::string& why) {
    return ParseError{code, std::string("interest.") + part, std::string("interest.") + part + ": " + why, ""};
  };
  Interest interest;
  if (text == "*") {
    interest.all = true;
    return interest;
  }
  for (size_t at = 0; at < text.size();) {
    const size_t space = std::min(text.find(' ', at), text.size());
    const std::string_view name = text.substr(at, space - at);
    if (name == "*") return fail(ErrorCode::invalid_value, "devices", "\"*\" stands alone, without device names");
    if (!isValidName(name)) {
      return fail(ErrorCode::invalid_value, "devices",
                  "device " + std::to_string(interest.devices.size() + 1) + " must be " + std::string(kNameRule) +
                      " (names one space apart)");
    }
    if (interest.devices.size() == kMaxInterestNames) {
      return fail(ErrorCode::out_of_range, "devices",
                  "more than " + std::to_string(kMaxInterestNames) + " names (\"*\" stands for more)");
    }
    interest.devices.emplace_back(name);
    at = space + 1;
    if (space + 1 == text.size()) return fail(ErrorCode::invalid_value, "devices", "ends with a space");
  }
  std::sort(interest.devices.begin(), interest.devices.end());
  const auto twice = std::adjacent_find(interest.devices.begin(), interest.devices.end());
  if (twice != interest.devices.end()) return fail(ErrorCode::invalid_value, "devices", *twice + " named twice");
  return interest;
}

}  // namespace rams::proto::json
