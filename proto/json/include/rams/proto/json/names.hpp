#pragma once
// Device serials and gateway ids: one rule for the wire, the REST routes, CSV headers and file names, so a
// name that got in anywhere can be used everywhere (no CR LF in a header, no '/' or NUL in a path or file
// name, no '*' that means "every device" in a subscribe).
#include <cstddef>
#include <string_view>

namespace rams::proto::json {

inline constexpr std::size_t kMaxNameLength = 64;
// The rule in words, for error messages.
inline constexpr std::string_view kNameRule =
    "1..64 characters of A-Z a-z 0-9 . _ -, starting with a letter or digit";

// 1..kMaxNameLength characters of [A-Za-z0-9._-], the first one a letter or a digit (so never "." or "..").
constexpr bool isValidName(std::string_view name) noexcept {
  if (name.empty() || name.size() > kMaxNameLength) return false;
  auto alnum = [](char c) { return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9'); };
  if (!alnum(name[0])) return false;
  for (const char c : name) {
    if (!alnum(c) && c != '.' && c != '_' && c != '-') return false;
  }
  return true;
}

}  // namespace rams::proto::json
