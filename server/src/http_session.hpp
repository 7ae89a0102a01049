// One HTTP/1.1 connection over a plain or TLS stream: (TLS handshake,) then reads a request (bounded header and
// body), then either upgrades to a WebSocket (/ws/gateway, /ws/live), answers a REST call on the query pool,
// streams a CSV export chunk by chunk, or serves a static file. Requests on one connection are handled one at a
// time. A template on the stream: included only by http_session_plain.cpp and http_session_tls.cpp.
#pragma once
#include <fstream>

#include "api.hpp"
#include "hub.hpp"
#include "rams/server/log.hpp"
#include "sessions.hpp"
#include "compression.hpp"
#include "static_files.hpp"

namespace rams::server::http_detail {

constexpr size_t kCsvChunkBytes = 64 * 1024;
// The parser's errors (malformed or oversized request), which get an answer; any other read error just closes.
inline const beast::error_category& kHttpErrors = http::make_error_code(http::error::bad_target).category();
// close_notify is sent and the peer's awaited at most this long before the socket closes.
constexpr auto kTlsShutdownTimeout = std::chrono::seconds(5);

template <class Stream>
class HttpSession : public std::enable_shared_from_this<HttpSession<Stream>> {
 public:
  HttpSession(Context& context, beast::tcp_stream stream, beast::flat_buffer buffer, ConnectionSlot slot)
      // stream_ is initialised before slot_ (declaration order), so the parameter still holds the certificate.
      : context_(context), stream_(makeStream(slot, std::move(stream))), slot_(std::move(slot)), api_(context),
        buffer_(std::move(buffer)) {
    beast::error_code error;
    const auto peer = beast::get_lowest_layer(stream_).socket().remote_endpoint(error);
    if (!error) peer_ = peer.address().to_string() + ":" + std::to_string(peer.port());
  }

  void run() {
    net::dispatch(stream_.get_executor(), [self = this->shared_from_this()] { self->start(); });
  }

 private:
  static Stream makeStream(const ConnectionSlot& slot, beast::tcp_stream tcp) {
    if constexpr (kIsTls<Stream>) {
      return Stream(std::move(tcp), slot.tls());
    } else {
      return tcp;
    }
  }

  // TLS: the handshake first (the detection's bytes are its start), bounded by tls_handshake_timeout_s.
  void start() {
    if constexpr (kIsTls<Stream>) {
      beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(context_.config.tls_handshake_timeout_s));
      // A bound member, not a lambda: Beast 1.81 constrains this overload's handler as void(error_code), which
      // only a variadic call operator satisfies (the handler is called with (error_code, bytes used)).
      stream_.async_handshake(Stream::server, buffer_.data(),
                              beast::bind_front_handler(&HttpSession::onHandshake, this->shared_from_this()));
    } else {
      read();
    }
  }

  void onHandshake(beast::error_code error, size_t used) {
    if (error) {
      ++context_.metrics.tls_handshake_failures;
      log(LogLevel::warn, "tls_handshake_failed",
          {{"peer", peer_}, {"tls", true},
           {"reason", error == beast::error::timeout ? "no handshake within --tls-handshake-timeout" : error.message()}});
      return;  // the socket closes with the session: there is no TLS session to shut down
    }
    ++context_.metrics.tls_handshakes;
    log(LogLevel::debug, "tls_handshake", {{"peer", peer_}, {"tls", true}});
    buffer_.consume(used);
    read();
  }

  void read() {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(context_.config.max_body_bytes);
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(context_.config.idle_timeout_s));
    http::async_read(stream_, buffer_, *parser_, [self = this->shared_from_this()](beast::error_code error, size_t) {
      self->onRead(error);
    });
  }

  void onRead(beast::error_code error) {
    if (error == http::error::end_of_stream || (error && error.category() != kHttpErrors)) {
      close();  // closed, reset, timed out, TLS failure: nothing to answer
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
    beast::get_lowest_layer(stream_).expires_never();
    if (path == "/ws/gateway") {
      // The gateway authenticates inside the protocol (gateway_hello carries its token).
      startGatewaySession<Stream>(context_, std::move(stream_), std::move(request), std::move(slot_));
      return;
    }
    if (path == "/ws/live") {
      // Token lookup touches the database: off the network thread.
      auto shared_request = std::make_shared<Request>(std::move(request));
      net::post(context_.query_pool, [self = this->shared_from_this(), shared_request] {
        auto principal = self->api_.authenticate(*shared_request);
        net::post(self->stream_.get_executor(), [self, shared_request, principal] {
          if (!principal) {
            ++self->context_.metrics.http_errors_4xx;
            self->send(errorResponse(http::status::unauthorized, "unauthorized", "a valid token is required for /ws/live",
                                     shared_request->version(), false));
            return;
          }
          startLiveSession<Stream>(self->context_, std::move(self->stream_), std::move(*shared_request), std::move(self->slot_),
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
    net::post(context_.query_pool, [self = this->shared_from_this(), shared_request] {
      auto result = std::make_shared<ApiResult>(self->api_.handle(*shared_request));
      // Compressed here, on the query pool, not on the connection's I/O thread.
      const bool gzip = acceptsGzip((*shared_request)[http::field::accept_encoding]);
      if (!result->csv) gzipResponse(*shared_request, result->response);
      net::post(self->stream_.get_executor(), [self, result, gzip] {
        const unsigned status = result->response.result_int();
        if (status >= 500) ++self->context_.metrics.http_errors_5xx;
        else if (status >= 400) ++self->context_.metrics.http_errors_4xx;
        if (result->csv) {
          self->streamCsv(std::move(result), gzip);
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
      gzipResponse(request, response);
    }
    send(std::move(response));
  }

  void send(Response response) {
    auto shared = std::make_shared<Response>(std::move(response));
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
    http::async_write(stream_, *shared, [self = this->shared_from_this(), shared](beast::error_code error, size_t) {
      if (error || !shared->keep_alive()) {
        self->close();
        return;
      }
      self->read();
    });
  }

  // Header, then one chunk per cursor step: the file is never built in memory and a slow client only slows
  // its own download (the next chunk is read from the database after the previous one was written). HTTP/1.0
  // has no chunked encoding: the body is sent as it is and ends with the connection (Connection: close).
  void streamCsv(std::shared_ptr<ApiResult> result, bool gzip) {
    csv_response_ = std::make_shared<http::response<http::empty_body>>(result->response.result(), result->response.version());
    for (const auto& field : result->response.base()) csv_response_->set(field.name_string(), field.value());
    csv_chunked_ = result->response.version() >= 11;
    // Compressed chunk by chunk (each flushed, so a slow export still arrives as it is read).
    csv_gzip_ = gzip && csv_chunked_ ? std::make_shared<GzipStream>() : nullptr;
    if (csv_gzip_) {
      csv_response_->set(http::field::content_encoding, "gzip");
      csv_response_->set(http::field::vary, "Accept-Encoding");
    }
    if (csv_chunked_) {
      csv_response_->keep_alive(result->response.keep_alive());
      csv_response_->chunked(true);
    } else {
      csv_response_->keep_alive(false);
      csv_response_->set(http::field::connection, "close");
    }
    csv_serializer_ = std::make_shared<http::response_serializer<http::empty_body>>(*csv_response_);
    csv_ = result->csv;
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
    http::async_write_header(stream_, *csv_serializer_, [self = this->shared_from_this()](beast::error_code error, size_t) {
      if (error) {
        self->close();
        return;
      }
      self->nextCsvChunk();
    });
  }

  void nextCsvChunk() {
    net::post(context_.query_pool, [self = this->shared_from_this()] {
      auto chunk = std::make_shared<std::string>();
      bool more = false;
      try {
        more = self->csv_->next(*chunk, kCsvChunkBytes);
        if (self->csv_gzip_) {
          auto packed = std::make_shared<std::string>();
          if (!self->csv_gzip_->write(*chunk, !more, *packed)) throw std::runtime_error("gzip failed");
          chunk = std::move(packed);
        }
      } catch (const std::exception& error) {
        log(LogLevel::error, "csv_export_failed", {{"reason", error.what()}});
        net::post(self->stream_.get_executor(), [self] { self->close(); });  // a truncated chunked body shows the failure
        return;
      }
      net::post(self->stream_.get_executor(), [self, chunk, more] { self->writeCsvChunk(chunk, more); });
    });
  }

  void writeCsvChunk(std::shared_ptr<std::string> chunk, bool more) {
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(30));
    auto done = [self = this->shared_from_this(), chunk, more](beast::error_code error, size_t) {
      if (error) {
        self->close();
        return;
      }
      if (more) {
        self->nextCsvChunk();
        return;
      }
      self->csv_.reset();  // returns the reader connection
      if (!self->csv_chunked_) {
        self->close();  // HTTP/1.0: the end of the connection is the end of the body
        return;
      }
      const bool keep_alive = self->csv_response_->keep_alive();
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
    } else if (csv_chunked_) {
      net::async_write(stream_, http::make_chunk(net::buffer(*chunk)), std::move(done));
    } else {
      net::async_write(stream_, net::buffer(*chunk), std::move(done));
    }
  }

  // Plain: FIN after the last byte. TLS: close_notify, waiting for the peer's at most kTlsShutdownTimeout; the
  // socket closes when the session goes.
  void close() {
    csv_.reset();
    csv_gzip_.reset();
    if constexpr (kIsTls<Stream>) {
      if (shutting_down_) return;
      shutting_down_ = true;
      beast::get_lowest_layer(stream_).expires_after(kTlsShutdownTimeout);
      stream_.async_shutdown([self = this->shared_from_this()](beast::error_code) {});
    } else {
      beast::error_code ignored;
      stream_.socket().shutdown(net::ip::tcp::socket::shutdown_send, ignored);
    }
  }

  Context& context_;
  Stream stream_;
  ConnectionSlot slot_;
  Api api_;
  beast::flat_buffer buffer_;
  std::string peer_;  // address:port, for the logs
  std::optional<http::request_parser<http::string_body>> parser_;
  std::shared_ptr<http::response<http::empty_body>> csv_response_;
  std::shared_ptr<http::response_serializer<http::empty_body>> csv_serializer_;
  std::shared_ptr<CsvCursor> csv_;
  std::shared_ptr<GzipStream> csv_gzip_;  // set: the export goes out gzip-compressed
  bool csv_chunked_ = true;  // false for an HTTP/1.0 request
  bool shutting_down_ = false;
};

}  // namespace rams::server::http_detail

namespace rams::server {

template <class Stream>
void startHttpSession(Context& context, beast::tcp_stream stream, beast::flat_buffer buffer, ConnectionSlot slot) {
  std::make_shared<http_detail::HttpSession<Stream>>(context, std::move(stream), std::move(buffer), std::move(slot))
      ->run();
}

}  // namespace rams::server
