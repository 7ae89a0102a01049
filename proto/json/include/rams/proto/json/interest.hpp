#pragma once
// The devices whose live samples the browsers of one server instance watch, as that instance announces them to
// the others on NATS (proto/README.md §3, subject rams.interest), so that another instance publishes a device's
// batches whole only while some instance watches it.
// Text: "*" (every device), or the watched serials one space apart (each a valid name, §2.1; at most
// kMaxInterestNames, none twice), or "" (none); checked on receipt.
#include <cstddef>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "rams/proto/json/codec.hpp"

namespace rams::proto::json {

// Past this many distinct devices an instance announces "*" instead (it watches more than it would say).
inline constexpr std::size_t kMaxInterestNames = 4096;

struct Interest {
  bool all = false;                  // "*": every device
  std::vector<std::string> devices;  // sorted, unique, at most kMaxInterestNames; empty when all
  bool empty() const { return !all && devices.empty(); }
  bool wants(std::string_view serial) const;
  bool operator==(const Interest&) const = default;
};

std::string serializeInterest(const Interest& interest);
// Hostile text: a ParseError naming the part that is wrong (field "interest.<part>"), never an exception. The
// names may come in any order; they are returned sorted.
std::variant<ParseError, Interest> parseInterest(std::string_view text) noexcept;

}  // namespace rams::proto::json
