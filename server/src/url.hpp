// Percent-encoding of URL parts (RFC 3986): decoding a request target into its path and query (splitTarget, in
// api.hpp) and encoding the values of a signed export link.
#pragma once
#include <string>
#include <string_view>

namespace rams::server {

// Unreserved characters stay, every other byte becomes %XX.
std::string percentEncode(const std::string& text);
// False on a malformed escape or an encoded NUL; plus_is_space for query keys and values.
bool percentDecode(std::string_view in, std::string& out, bool plus_is_space);

}  // namespace rams::server
