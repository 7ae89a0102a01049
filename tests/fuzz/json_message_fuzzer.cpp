// libFuzzer target for the framed JSON parser. Beyond "no crash, no sanitizer report": whatever the parser
// accepts must serialize to canonical text that parses back to the same message and serializes identically.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "rams/proto/json/codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace rams::proto::json;
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const ParseResult result = parseMessage(text);
  const auto* message = std::get_if<Message>(&result);
  if (message == nullptr) {
    if (std::get<ParseError>(result).message.empty()) std::abort();  // every error must say what was wrong
    return 0;
  }
  const std::string canonical = serialize(*message);
  const ParseResult again = parseMessage(canonical);
  const auto* reparsed = std::get_if<Message>(&again);
  if (reparsed == nullptr || !(*reparsed == *message) || serialize(*reparsed) != canonical) std::abort();
  return 0;
}
