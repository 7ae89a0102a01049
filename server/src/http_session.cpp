// One HTTP/1.1 connection: reads a request (bounded header and body), then either upgrades to a WebSocket
// (/ws/gateway, /ws/live), answers a REST call on the query pool, streams a CSV export chunk by chunk, or serves
// a static file. Requests on one connection are handled one at a time.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>

#include "api.hpp"
#include "hub.hpp"
#include "rams/server/log.hpp"
#include "sessions.hpp"

namespace rams::server {

namespace {

constexpr size_t kCsvChunkBytes = 64 * 1024;
constexpr uintmax_t kMaxStaticFileBytes = 32 << 20;

std::string contentType(const std::filesystem::path& path) {
  const auto ext = path.extension().string();
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json" || ext == ".map") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".woff2") return "font/woff2";
  if (ext == ".txt") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

// Vite names built assets name-HASH.ext (hash of the content): those never change and may be cached for a year;
// everything else (index.html above all) is revalidated so a new build shows at once.
bool isHashedAsset(const std::filesystem::path& path) {
  const std::string stem = path.stem().string();
  const auto dash = stem.rfind('-');
  if (dash == std::string::npos || stem.size() - dash - 1 < 8) return false;
  return std::all_of(stem.begin() + static_cast<std::ptrdiff_t>(dash) + 1, stem.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-'; });
}

// A plain path without a file extension (/devices/x): a route of the dashboard, not a missing file. Anything
// odd (empty or dot segments, backslashes) stays a 404.
bool isDashboardRoute(const std::string& path) {
  if (path.size() < 2 || path[0] != '/' || path.starts_with("/ws/")) return false;
  if (path.find("//") != std::string::npos || path.find('\\') != std::string::npos) return false;
  const auto last = path.rfind('/');
  if (path.find('.') != std::string::npos && path.find('.') < last) return false;  // dot segments, dotted dirs
  return path.find('.', last) == std::string::npos;
}

// Resolves a URL path under the web root; nullopt when it escapes the root or names nothing servable.
std::optional<std::filesystem::path> staticPath(const std::string& web_root, const std::string& url_path) {
  namespace fs = std::filesystem;
  std::error_code error;
  const fs::path root = fs::weakly_canonical(fs::path(web_root), error);
  if (error) return std::nullopt;
  fs::path relative = fs::path(url_path).relative_path();
  for (const auto& part : relative) {
    if (part == ".." || part == "." || part.string().find('\\') != std::string::npos) return std::nullopt;
  }
  fs::path candidate = root / relative;
  if (url_path.empty() || url_path.back() == '/') candidate /= "index.html";
  const fs::path resolved = fs::weakly_canonical(candidate, error);
  if (error) return std::nullopt;
  // Symlinks that lead out of the root are refused as well.
  const auto mismatch = std::mismatch(root.begin(), root.end(), resolved.begin(), resolved.end());
  if (mismatch.first != root.end()) return std::nullopt;
  if (!fs::is_regular_file(resolved, error)) return std::nullopt;
  return resolved;
}

class HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot)
      : context_(context), stream_(std::move(socket)), slot_(std::move(slot)), api_(context) {}

  void run() {
    net::dispatch(stream_.get_executor(), [self = shared_from_this()] { self->read(); });
  }

 private:
  void read() {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(context_.config.max_body_bytes);
    stream_.expires_after(std::chrono::seconds(context_.config.idle_timeout_s));
    http::async_read(stream_, buffer_, *parser_, [self = shared_from_this()](beast::error_code error, size_t) {
      self->onRead(error);
    });
  }

  void onRead(beast::error_code error) {
    if (error == http::error::end_of_stream || error == beast::error::timeout || error == net::error::eof ||
        error == net::error::connection_reset || error == net::error::operation_aborted) {
      close();
      return;
    }
    if (error) {
      // Malformed or oversized request: answer once, then close (the stream position is unknown).
      ++context_.metrics.http_requests;
      ++context_.metrics.http_errors_4xx;
      const bool too_big = error == http::error::body_limit || error == http::error::header_limit ||
                           error == http::error::buffer_overflow;
      auto response = errorResponse(too_big ? http::status::payload_too_large : http::status::bad_request,
                                    too_big ? "too_large" : "bad_request",
                                    too_big ? "request header or body over the limit" : "malformed HTTP request: " + error.message(),
                                    11, false);
      send(std::move(response));
      return;
    }
    auto request = parser_->release();
    ++context_.metrics.http_requests;
    std::string path;
    std::vector<std::pair<std::string, std::string>> query;
    const bool target_ok = splitTarget(request.target(), path, query);
    if (websocket::is_upgrade(request)) {
      upgrade(std::move(request), target_ok ? path : "");
      return;
    }
    if (!target_ok) {
      ++context_.metrics.http_errors_4xx;
      send(errorResponse(http::status::bad_request, "bad_target", "the request target is malformed", request.version(),
                         request.keep_alive()));
      return;
    }
    if (target_ok && (path.starts_with("/api/") || path == "/healthz" || path == "/metrics")) {
      runApi(std::move(request));
      return;
    }
    serveStatic(request, target_ok ? std::optional<std::string>(path) : std::nullopt);
  }

  void upgrade(Request request, const std::string& path) {
    stream_.expires_never();
    if (path == "/ws/gateway") {
      // The gateway authenticates inside the protocol (gateway_hello carries its token).
      startGatewaySession(context_, std::move(stream_), std::move(request), std::move(slot_));
      return;
    }
    if (path == "/ws/live") {
      // Token lookup touches the database: off the network thread.
      auto shared_request = std::make_shared<Request>(std::move(request));
      net::post(context_.query_pool, [self = shared_from_this(), shared_request] {
        auto principal = self->api_.authenticate(*shared_request);
        net::post(self->stream_.get_executor(), [self, shared_request, principal] {
          if (!principal) {
            ++self->context_.metrics.http_errors_4xx;
            self->send(errorResponse(http::status::unauthorized, "unauthorized", "a valid token is required for /ws/live",
                                     shared_request->version(), false));
            return;
          }
          startLiveSession(self->context_, std::move(self->stream_), std::move(*shared_request), std::move(self->slot_),
                           principal->name);
        });
      });
      return;
    }
    ++context_.metrics.http_errors_4xx;
    send(errorResponse(http::status::not_found, "no_route", "no WebSocket endpoint " + path, request.version(), false));
  }

  void runApi(Request request) {
    auto shared_request = std::make_shared<Request>(std::move(request));
    net::post(context_.query_pool, [self = shared_from_this(), shared_request] {
      auto result = std::make_shared<ApiResult>(self->api_.handle(*shared_request));
      net::post(self->stream_.get_executor(), [self, result] {
        const unsigned status = result->response.result_int();
        if (status >= 500) ++self->context_.metrics.http_errors_5xx;
        else if (status >= 400) ++self->context_.metrics.http_errors_4xx;
        if (result->csv) {
          self->streamCsv(std::move(result));
        } else {
          self->send(std::move(result->response));
        }
      });
    });
  }

  void serveStatic(const Request& request, const std::optional<std::string>& path) {
    if (request.method() != http::verb::get && request.method() != http::verb::head) {
      ++context_.metrics.http_errors_4xx;
      send(errorResponse(http::status::method_not_allowed, "method_not_allowed", "static files are GET only",
                         request.version(), request.keep_alive()));
      return;
    }
    auto file = path ? staticPath(context_.config.web_root, *path) : std::nullopt;
    // The dashboard routes in the browser (/devices/..., /tests/...): an extension-less path that names no file
    // gets index.html, so a reload or a shared link works.
    if (!file && path && isDashboardRoute(*path)) {
      file = staticPath(context_.config.web_root, "/");
    }
    std::error_code error;
    if (!file || std::filesystem::file_size(*file, error) > kMaxStaticFileBytes || error) {
      ++context_.metrics.http_errors_4xx;
      send(errorResponse(http::status::not_found, "not_found", "no such file", request.version(), request.keep_alive()));
      return;
    }
    std::ifstream in(*file, std::ios::binary);
    std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    Response response{http::status::ok, request.version()};
    response.set(http::field::content_type, contentType(*file));
    response.set("X-Content-Type-Options", "nosniff");
    response.set(http::field::cache_control,
                 isHashedAsset(*file) ? "public, max-age=31536000, immutable" : "no-cache");
    response.keep_alive(request.keep_alive());
    if (request.method() == http::verb::head) {
      response.content_length(body.size());
    } else {
      response.body() = std::move(body);
      response.prepare_payload();
    }
    send(std::move(response));
  }

  void send(Response response) {
    auto shared = std::make_shared<Response>(std::move(response));
    stream_.expires_after(std::chrono::seconds(30));
    http::async_write(stream_, *shared, [self = shared_from_this(), shared](beast::error_code error, size_t) {
      if (error || !shared->keep_alive()) {
        self->close();
        return;
      }
      self->read();
    });
  }

  // Header, then one chunk per cursor step: the file is never built in memory and a slow client only slows
  // its own download (the next chunk is read from the database after the previous one was written).
  void streamCsv(std::shared_ptr<ApiResult> result) {
    csv_response_ = std::make_shared<http::response<http::empty_body>>(result->response.result(), result->response.version());
    for (const auto& field : result->response.base()) csv_response_->set(field.name_string(), field.value());
    csv_response_->keep_alive(result->response.keep_alive());
    csv_response_->chunked(true);
    csv_serializer_ = std::make_shared<http::response_serializer<http::empty_body>>(*csv_response_);
    csv_ = result->csv;
    stream_.expires_after(std::chrono::seconds(30));
    http::async_write_header(stream_, *csv_serializer_, [self = shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->close();
        return;
      }
      self->nextCsvChunk();
    });
  }

  void nextCsvChunk() {
    net::post(context_.query_pool, [self = shared_from_this()] {
      auto chunk = std::make_shared<std::string>();
      bool more = false;
      try {
        more = self->csv_->next(*chunk, kCsvChunkBytes);
      } catch (const std::exception& error) {
        log(LogLevel::error, "csv_export_failed", {{"reason", error.what()}});
        net::post(self->stream_.get_executor(), [self] { self->close(); });  // a truncated chunked body shows the failure
        return;
      }
      net::post(self->stream_.get_executor(), [self, chunk, more] { self->writeCsvChunk(chunk, more); });
    });
  }

  void writeCsvChunk(std::shared_ptr<std::string> chunk, bool more) {
    stream_.expires_after(std::chrono::seconds(30));
    auto done = [self = shared_from_this(), chunk, more](beast::error_code error, size_t) {
      if (error) {
        self->close();
        return;
      }
      if (more) {
        self->nextCsvChunk();
        return;
      }
      const bool keep_alive = self->csv_response_->keep_alive();
      self->csv_.reset();  // returns the reader connection
      net::async_write(self->stream_, http::make_chunk_last(), [self, keep_alive](beast::error_code e, size_t) {
        if (e || !keep_alive) {
          self->close();
          return;
        }
        self->read();
      });
    };
    if (chunk->empty()) {
      done({}, 0);
    } else {
      net::async_write(stream_, http::make_chunk(net::buffer(*chunk)), std::move(done));
    }
  }

  void close() {
    csv_.reset();
    beast::error_code ignored;
    stream_.socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
  }

  Context& context_;
  beast::tcp_stream stream_;
  ConnectionSlot slot_;
  Api api_;
  beast::flat_buffer buffer_;
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<http::response<http::empty_body>> csv_response_;
  std::shared_ptr<http::response_serializer<http::empty_body>> csv_serializer_;
  std::shared_ptr<CsvCursor> csv_;
};

}  // namespace

void startHttpSession(Context& context, net::ip::tcp::socket socket, ConnectionSlot slot) {
  std::make_shared<HttpSession>(context, std::move(socket), std::move(slot))->run();
}

}  // namespace rams::server
