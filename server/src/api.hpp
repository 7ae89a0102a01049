// REST API (/api/v1, /healthz, /metrics): routing, authentication by bearer token, JSON errors {code, message}.
// Handlers run on the query pool with a reader connection; writes go through the writer thread.
#pragma once
#include <boost/beast/http.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "context.hpp"
#include "rams/server/store.hpp"

namespace rams::server {

namespace http = boost::beast::http;
using Response = http::response<http::string_body>;

struct Principal {
  std::string name;  // token name, or "anonymous"
  Role role;
  bool anonymous = false;  // no token given (anonymous viewing allowed)
};

// Pulls CSV text out of the database in chunks, holding one reader connection until finished.
class CsvCursor {
 public:
  virtual ~CsvCursor() = default;
  // Appends up to about max_bytes of CSV to out; returns false once everything has been produced.
  virtual bool next(std::string& out, size_t max_bytes) = 0;
};

struct ApiResult {
  Response response;                 // complete response, or the header of a CSV export
  std::shared_ptr<CsvCursor> csv;    // set: stream the body chunked from this cursor
};

class Api {
 public:
  explicit Api(Context& context) : context_(context) {}
  ApiResult handle(const http::request<http::string_body>& request);
  // Token from "Authorization: Bearer ..." or the "token" query parameter (browsers cannot set WebSocket headers).
  std::optional<Principal> authenticate(const http::request<http::string_body>& request);

 private:
  Context& context_;
};

Response errorResponse(http::status status, const std::string& code, const std::string& message, unsigned version,
                       bool keep_alive);
// Splits "/a/b?x=1&y=2" and percent-decodes; returns false on a malformed target.
bool splitTarget(std::string_view target, std::string& path, std::vector<std::pair<std::string, std::string>>& query);

}  // namespace rams::server
