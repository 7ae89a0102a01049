// CSV exports: one device's or one test's rows, streamed in chunks (RFC 4180 text, times also in ISO-8601 UTC).
#pragma once
#include <string>
#include <vector>

#include "rest.hpp"

namespace rams::server::rest {

// The answer's header now; its body is pulled chunk by chunk by the HTTP session (ApiResult::csv).
ApiResult csvResult(Call& call, std::vector<Segment> segments, const std::string& filename);

}  // namespace rams::server::rest
