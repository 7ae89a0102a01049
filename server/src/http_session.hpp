// One HTTP/1.1 connection over a plain or TLS stream: (TLS handshake,) then reads a request (bounded header and
// body), then either upgrades to a WebSocket (/ws/gateway, /ws/live), answers a REST call on the query pool,
// streams a CSV export chunk by chunk, or serves a static file. Requests on one connection are handled one at a
// time. A template on the stream: included only by http_session_plain.cpp and http_session_tls.cpp.
// Over 400 lines: one connection's state machine on one strand (read, dispatch, one outstanding write, upgrade);
// split, its members would be shared across files.
#pragma once
#include <algorithm>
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

// On every answer: the dashboard loads only its own files (its icon is a data: URL), no page may frame it, and
// no URL leaks to another site in a Referer.
template <class Body>
void addSecurityHeaders(http::response<Body>& response) {
  response.set("Content-Security-Policy",
               "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'; base-uri 'none'; form-action 'self'");
  response.set("Referrer-Policy", "no-referrer");
  response.set("X-Content-Type-Options", "nosniff");
  response.set("X-Frame-Options", "DENY");
}

// The Host header without its port ("[::1]:8080" -> "::1").
inline std::string hostName(std::string_view host) {
  if (host.starts_with('[')) {
    const auto close = host.find(']');
    return std::string(host.substr(1, close == std::string_view::npos ? std::string_view::npos : close - 1));
  }
  return std::string(host.substr(0, host.find(':')));
}

// Bound to a non-loopback address, a request must name this server: an IP literal, localhost or an
// --allowed-host. A page on attacker.example whose name was re-pointed at this server (DNS rebinding) sends
// Host: attacker.example and is refused.
inline bool hostAllowed(const ServerConfig& config, std::string_view host_header) {
  beast::error_code error;
  const auto listen = net::ip::make_address(config.listen_address, error);
  if (!error && listen.is_loopback()) return true;
  if (host_header.empty()) return true;  // HTTP/1.0; browsers always send Host
  std::string host = hostName(host_header);
  for (auto& c : host) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  net::ip::make_address(host, error);
  if (!error || host == "localhost") return true;
  return std::any_of(config.allowed_hosts.begin(), config.allowed_hosts.end(), [&](const std::string& allowed) {
    return beast::iequals(allowed, host);
  });
}

// A browser opening /ws/live from another site's page: its Origin is neither this server (as the browser
// named it in Host, either scheme: a TLS proxy in front changes it) nor an --allowed-origin. No Origin: not a
// browser (gateway, tool), allowed.
inline bool originAllowed(const ServerConfig& config, const Request& request) {
  const auto origin = request[http::field::origin];
  if (origin.empty()) return true;
  const std::string host(request[http::field::host]);
  if (beast::iequals(origin, "http://" + host) || beast::iequals(origin, "https://" + host)) return true;
  return std::any_of(config.allowed_origins.begin(), config.allowed_origins.end(),
                     [&](const std::string& allowed) { return beast::iequals(allowed, origin); });
}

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
      beast::get_lowest_layer(stream_).expires_at(
          std::min(slot_.handshakeDeadline(),
                   std::chrono::steady_clock::now() + std::chrono::seconds(context_.config.tls_handshake_timeout_s)));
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

  // A request must arrive whole within a fixed deadline, never one renewed per byte: for a new connection the
  // handshake deadline counted from accept, on a kept-alive one --handshake-timeout from the request's first
  // byte, which may take --idle-timeout to come.
  void read() {
    if (slot_.kind() == ConnectionClass::pending) {
      readRequest(slot_.handshakeDeadline());
      return;
    }
    if (buffer_.size() > 0) {
      readRequest(std::chrono::steady_clock::now() + std::chrono::seconds(context_.config.handshake_timeout_s));
      return;
    }
    beast::get_lowest_layer(stream_).expires_after(std::chrono::seconds(context_.config.idle_timeout_s));
    stream_.async_read_some(buffer_.prepare(16 * 1024), [self = this->shared_from_this()](beast::error_code error, size_t n) {
      self->buffer_.commit(n);
      if (error) {
        self->close();
        return;
      }
      self->readRequest(std::chrono::steady_clock::now() + std::chrono::seconds(self->context_.config.handshake_timeout_s));
    });
  }

  void readRequest(std::chrono::steady_clock::time_point deadline) {
    parser_.emplace();
    parser_->header_limit(16 * 1024);
    parser_->body_limit(context_.config.max_body_bytes);
    beast::get_lowest_layer(stream_).expires_at(deadline);
    http::async_read(stream_, buffer_, *parser_, [self = this->shared_from_this()](beast::error_code error, size_t) {
      self->onRead(error);
    });
  }

  // A request without a token puts the connection in the anonymous class, one with a token in the operator
  // class (a token that then fails authentication gets its 401 and the connection closes, see runApi); an
  // operator connection stays one for its static files. False: that budget is full, answered 503 and closed.
  bool classify(const Request& request, bool has_token) {
    const ConnectionClass wanted = has_token || slot_.kind() == ConnectionClass::operator_
                                       ? ConnectionClass::operator_
                                       : ConnectionClass::anonymous;
    return admitAs(wanted, request);
  }

  bool admitAs(ConnectionClass wanted, const Request& request) {
    if (slot_.become(wanted)) return true;
    const bool per_address = wanted == ConnectionClass::anonymous &&
                             context_.admission.count(ConnectionClass::anonymous) < context_.admission.limit(wanted);
    const std::string budget = per_address ? "--max-connections-per-address " + std::to_string(context_.admission.perAddressLimit())
                                           : "--max-" + std::string(connectionClassName(wanted)) + "-connections " +
                                                 std::to_string(context_.admission.limit(wanted));
    ++context_.metrics.http_errors_5xx;
    auto response = errorResponse(http::status::service_unavailable, "busy",
                                  "the server is at its " + std::string(connectionClassName(wanted)) +
                                      " connection budget (" + budget + "); try again later",
                                  request.version(), false);
    response.set(http::field::retry_after, "5");
    send(std::move(response));
    return false;
  }

  static bool carriesToken(const Request& request, const std::vector<std::pair<std::string, std::string>>& query) {
    if (request[http::field::authorization].starts_with("Bearer ") && request[http::field::authorization].size() > 7) return true;
    return std::any_of(query.begin(), query.end(), [](const auto& item) { return item.first == "token" && !item.second.empty(); });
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
    if (!hostAllowed(context_.config, request[http::field::host])) {
      ++context_.metrics.http_errors_4xx;
      log(LogLevel::warn, "host_refused", {{"peer", peer_}, {"host", std::string(request[http::field::host])}});
      send(errorResponse(http::status::bad_request, "bad_host",
                         "Host '" + std::string(request[http::field::host]) +
                             "' is not this server's name; the operator can allow it with --allowed-host",
                         request.version(), false));
      return;
    }
    // A gateway stays pending until its hello; /ws/live is classified once its token has been checked.
    const bool upgrade_pending = websocket::is_upgrade(request) && target_ok && (path == "/ws/gateway" || path == "/ws/live");
    if (!upgrade_pending && !classify(request, carriesToken(request, query))) return;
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
      // A write's body is JSON, said so: a form or a text/plain body (what another site's page can send without
      // asking) is refused before anything else.
      const auto media = request[http::field::content_type].substr(0, request[http::field::content_type].find(';'));
      if (request.method() != http::verb::get && request.method() != http::verb::head && !request.body().empty() &&
          !beast::iequals(beast::string_view(media.data(), media.size()), "application/json")) {
        ++context_.metrics.http_errors_4xx;
        send(errorResponse(http::status::unsupported_media_type, "unsupported_media_type",
                           "a request body must be sent as Content-Type: application/json", request.version(),
                           request.keep_alive()));
        return;
      }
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
      if (!originAllowed(context_.config, request)) {
        ++context_.metrics.http_errors_4xx;
        log(LogLevel::warn, "origin_refused", {{"peer", peer_}, {"origin", std::string(request[http::field::origin])}});
        send(errorResponse(http::status::forbidden, "bad_origin",
                           "a page from " + std::string(request[http::field::origin]) +
                               " may not open /ws/live; the operator can allow it with --allowed-origin",
                           request.version(), false));
        return;
      }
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
          const auto kind = principal->anonymous ? ConnectionClass::anonymous : ConnectionClass::operator_;
          if (!self->admitAs(kind, *shared_request)) {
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
      const Encoding encoding = chooseEncoding((*shared_request)[http::field::accept_encoding]);
      if (!result->csv) compressResponse(*shared_request, result->response);
      net::post(self->stream_.get_executor(), [self, result, encoding] {
        const unsigned status = result->response.result_int();
        // A rejected token does not keep the operator place it was given on trust.
        if (status == 401) result->response.keep_alive(false);
        if (status >= 500) ++self->context_.metrics.http_errors_5xx;
        else if (status >= 400) ++self->context_.metrics.http_errors_4xx;
        if (result->csv) {
          self->streamCsv(std::move(result), encoding);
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
      compressResponse(request, response);
    }
    send(std::move(response));
  }

  void send(Response response) {
    addSecurityHeaders(response);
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
  void streamCsv(std::shared_ptr<ApiResult> result, Encoding encoding) {
    csv_response_ = std::make_shared<http::response<http::empty_body>>(result->response.result(), result->response.version());
    for (const auto& field : result->response.base()) csv_response_->set(field.name_string(), field.value());
    csv_chunked_ = result->response.version() >= 11;
    // Compressed chunk by chunk (each flushed, so a slow export still arrives as it is read).
    csv_compress_ = encoding != Encoding::identity && csv_chunked_ ? std::make_shared<CompressStream>(encoding) : nullptr;
    if (csv_compress_) {
      csv_response_->set(http::field::content_encoding, encodingName(encoding));
      csv_response_->set(http::field::vary, "Accept-Encoding");
    }
    if (csv_chunked_) {
      csv_response_->keep_alive(result->response.keep_alive());
      csv_response_->chunked(true);
    } else {
      csv_response_->keep_alive(false);
      csv_response_->set(http::field::connection, "close");
    }
    addSecurityHeaders(*csv_response_);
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
        if (self->csv_compress_) {
          auto packed = std::make_shared<std::string>();
          if (!self->csv_compress_->write(*chunk, !more, *packed)) throw std::runtime_error("compression failed");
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
    csv_compress_.reset();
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
  std::shared_ptr<CompressStream> csv_compress_;  // set: the export goes out compressed (br or gzip)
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
