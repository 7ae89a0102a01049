#include "auth.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <algorithm>
#include <charconv>
#include <map>
#include <vector>

#include "api.hpp"
#include "rams/server/log.hpp"
#include "storage.hpp"

namespace rams::server {

namespace {

// Compares a signature taken from a request with the expected one in constant time, so that the time an answer
// takes says nothing about how much of a forged signature was right.
bool signatureMatches(std::string_view given, const std::string& expected) {
  return given.size() == expected.size() && CRYPTO_memcmp(given.data(), expected.data(), expected.size()) == 0;
}

}  // namespace

std::string exportSignature(const std::string& path, int64_t expires_s, const std::string& by,
                            const std::array<std::string, 3>& span) {
  static const std::string key = newToken();
  std::string text;
  for (const std::string& field : {path, std::to_string(expires_s), by, span[0], span[1], span[2]}) {
    text += std::to_string(field.size()) + ":" + field + "\n";
  }
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  HMAC(EVP_sha256(), key.data(), static_cast<int>(key.size()), reinterpret_cast<const unsigned char*>(text.data()),
       text.size(), digest, &length);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < length; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::optional<Principal> Api::authenticate(const http::request<http::string_body>& request) {
  std::string token;
  const auto header = request[http::field::authorization];
  if (header.starts_with("Bearer ")) token = std::string(header.substr(7));
  std::string path;
  std::vector<std::pair<std::string, std::string>> query;
  const bool target_ok = splitTarget(request.target(), path, query);
  auto queryValue = [&](const std::string& name) {
    for (const auto& [key, value] : query) {
      if (key == name) return value;
    }
    return std::string();
  };
  // A token in a URL ends up in histories, logs and Referer headers: only browsers' WebSockets, which cannot send
  // headers, may carry one there. Downloads use signed links that expire (export-link).
  if (token.empty() && target_ok && request.method() == http::verb::get && path == "/ws/live") token = queryValue("token");
  if (token.empty() && target_ok && request.method() == http::verb::get && !queryValue("signature").empty()) {
    int64_t expires_s = 0;
    const std::string expires = queryValue("expires"), by = queryValue("by");
    const std::array<std::string, 3> span = {queryValue("from_ns"), queryValue("to_ns"), queryValue("device")};
    // Each key once and only the signed ones: the handler reads the last of a repeated key, this the first.
    std::map<std::string, int> seen;
    bool query_ok = true;
    for (const auto& [key, value] : query) {
      const bool known = key == "expires" || key == "signature" ||
                         std::find(kSignedSpanKeys.begin(), kSignedSpanKeys.end(), key) != kSignedSpanKeys.end();
      if (!known || ++seen[key] > 1) query_ok = false;
    }
    const auto [end, ec] = std::from_chars(expires.data(), expires.data() + expires.size(), expires_s);
    if (!query_ok || ec != std::errc() || end != expires.data() + expires.size() ||
        !(path.ends_with("/export.csv") || path.ends_with("/export.json")) || expires_s < nowNs() / 1'000'000'000 ||
        !signatureMatches(queryValue("signature"), exportSignature(path, expires_s, by, span))) {
      ++context_.metrics.auth_failures;
      return std::nullopt;
    }
    return Principal{by, Role::viewer, by == "anonymous"};
  }
  if (token.empty()) {
    if (context_.config.anonymous_viewer) return Principal{"anonymous", Role::viewer, true};
    return std::nullopt;
  }
  if (token.size() > 256) return std::nullopt;
  auto lease = context_.readers.acquire();
  auto info = context_.tokens.find(lease.db(), token);
  if (!info || info->role == Role::gateway) {
    ++context_.metrics.auth_failures;
    return std::nullopt;
  }
  return Principal{info->name, info->role};
}

}  // namespace rams::server
