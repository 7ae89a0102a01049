// Who a request speaks for: a bearer token (user tokens only; gateway tokens grant no REST rights), a token in
// the query of /ws/live (browsers cannot set WebSocket headers), or a signed export link that expires. Api::
// authenticate (auth.cpp) applies these rules; export-link (handlers_exports.cpp) signs the links.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

namespace rams::server {

// Signed export links: valid this long, signed with a key that lives as long as the process (a restart only
// ends the links still open).
inline constexpr int64_t kExportLinkSeconds = 300;

// The query keys a signed link carries; the span and the device filter are signed too, so a link cannot be
// widened to other rows. Nothing else may appear in a signed link's query.
inline constexpr std::array<std::string_view, 4> kSignedSpanKeys = {"from_ns", "to_ns", "device", "by"};

// span: the values of from_ns, to_ns, device ('' when absent). Each field is length-prefixed, so no two
// different sets of values sign the same text.
std::string exportSignature(const std::string& path, int64_t expires_s, const std::string& by,
                            const std::array<std::string, 3>& span = {});

}  // namespace rams::server
