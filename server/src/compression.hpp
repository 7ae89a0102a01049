// Brotli or gzip for HTTP responses (libbrotlienc; zlib's deflate with the gzip wrapper): JSON, CSV and the
// dashboard's text files are sent compressed when the client's Accept-Encoding allows it, brotli first (smaller).
#pragma once
#include <brotli/encode.h>
#include <zlib.h>

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

namespace rams::server {

// Smaller bodies are sent as they are: the gzip header and a round trip through zlib cost more than they save.
inline constexpr size_t kCompressMinBytes = 1024;

enum class Encoding { identity, gzip, br };

/// True when Accept-Encoding lists the coding (or *) without q=0.
bool acceptsCoding(std::string_view accept_encoding, std::string_view coding);
inline bool acceptsGzip(std::string_view accept_encoding) { return acceptsCoding(accept_encoding, "gzip"); }
/// br when accepted, else gzip when accepted, else identity.
Encoding chooseEncoding(std::string_view accept_encoding);
/// The Content-Encoding value ("br", "gzip"; identity: "").
const char* encodingName(Encoding encoding);
/// Text worth compressing: JSON, CSV, HTML, JavaScript, CSS, SVG, plain text (images and fonts are compressed).
bool compressibleType(std::string_view content_type);
/// data in the encoding (gzip or br); nullopt when the library fails (the caller sends the body as it is).
std::optional<std::string> compress(std::string_view data, Encoding encoding);
inline std::optional<std::string> gzip(std::string_view data) { return compress(data, Encoding::gzip); }

/// Compresses a complete Beast string-body response in place when the request accepts br or gzip and the body is
/// text of at least kCompressMinBytes (a template so that this header needs no Beast).
template <class Request, class Response>
void compressResponse(const Request& request, Response& response) {
  if (response.body().size() < kCompressMinBytes || !compressibleType(response["Content-Type"])) return;
  response.set("Vary", "Accept-Encoding");  // caches keep the encodings apart
  const Encoding encoding = chooseEncoding(request["Accept-Encoding"]);
  if (encoding == Encoding::identity || !response["Content-Encoding"].empty()) return;
  auto packed = compress(response.body(), encoding);
  if (!packed) return;
  response.body() = std::move(*packed);
  response.set("Content-Encoding", encodingName(encoding));
  response.prepare_payload();
}

/// gzip or br of a body produced in pieces (the chunked CSV export): each piece's output as soon as the library
/// gives it (flushed, so each chunk decodes on arrival).
class CompressStream {
 public:
  explicit CompressStream(Encoding encoding = Encoding::gzip);
  ~CompressStream();
  CompressStream(const CompressStream&) = delete;
  CompressStream& operator=(const CompressStream&) = delete;
  /// Compresses input and appends what comes out to out; finish ends the stream (trailer included).
  bool write(std::string_view input, bool finish, std::string& out);

 private:
  bool writeGzip(std::string_view input, bool finish, std::string& out);
  bool writeBrotli(std::string_view input, bool finish, std::string& out);
  Encoding encoding_;
  z_stream stream_{};
  BrotliEncoderState* brotli_ = nullptr;
  bool ok_ = false;
};
using GzipStream = CompressStream;

}  // namespace rams::server
