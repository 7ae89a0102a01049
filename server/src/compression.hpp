// gzip for HTTP responses (zlib's deflate with the gzip wrapper): JSON, CSV and the dashboard's text files are sent
// compressed when the client's Accept-Encoding allows it.
#pragma once
#include <zlib.h>

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace rams::server {

// Smaller bodies are sent as they are: the gzip header and a round trip through zlib cost more than they save.
inline constexpr size_t kCompressMinBytes = 1024;

/// True when Accept-Encoding lists gzip (or *) without q=0.
bool acceptsGzip(std::string_view accept_encoding);
/// Text worth compressing: JSON, CSV, HTML, JavaScript, CSS, SVG, plain text (images and fonts are compressed).
bool compressibleType(std::string_view content_type);
/// The gzip member of data; nullopt when zlib fails (the caller sends the body as it is).
std::optional<std::string> gzip(std::string_view data);

/// Compresses a complete Beast string-body response in place when the request accepts gzip and the body is text
/// of at least kCompressMinBytes (a template so that this header needs no Beast).
template <class Request, class Response>
void gzipResponse(const Request& request, Response& response) {
  if (response.body().size() < kCompressMinBytes || !compressibleType(response["Content-Type"])) return;
  response.set("Vary", "Accept-Encoding");  // caches keep the two encodings apart
  if (!acceptsGzip(request["Accept-Encoding"]) || !response["Content-Encoding"].empty()) return;
  auto packed = gzip(response.body());
  if (!packed) return;
  response.body() = std::move(*packed);
  response.set("Content-Encoding", "gzip");
  response.prepare_payload();
}

/// gzip of a body produced in pieces (the chunked CSV export): each piece's output as soon as zlib gives it.
class GzipStream {
 public:
  GzipStream();
  ~GzipStream();
  GzipStream(const GzipStream&) = delete;
  GzipStream& operator=(const GzipStream&) = delete;
  /// Compresses input and appends what zlib emits to out; finish ends the member (trailer included).
  bool write(std::string_view input, bool finish, std::string& out);

 private:
  z_stream stream_{};
  bool ok_ = false;
};

}  // namespace rams::server
