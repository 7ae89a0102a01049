#include "compression.hpp"

#include <algorithm>
#include <cctype>

namespace rams::server {

namespace {
constexpr int kLevel = 6;        // zlib's default: most of level 9's ratio at a fraction of its time
constexpr int kGzipWindow = 15 + 16;  // 32 KiB window, +16 = gzip wrapper instead of zlib's
constexpr int kBrotliQuality = 5;     // of 11: about gzip -6's speed with a smaller result; 10-11 are for offline

std::string lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::string_view trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}
}  // namespace

bool acceptsCoding(std::string_view header, std::string_view wanted) {
  const std::string text = lower(header);
  std::string_view rest = text;
  while (!rest.empty()) {
    const auto comma = rest.find(',');
    std::string_view item = trim(rest.substr(0, comma));
    rest = comma == std::string_view::npos ? std::string_view() : rest.substr(comma + 1);
    const auto semicolon = item.find(';');
    const std::string_view coding = trim(item.substr(0, semicolon));
    if (coding != wanted && coding != "*") continue;
    if (semicolon == std::string_view::npos) return true;
    std::string_view params = trim(item.substr(semicolon + 1));
    if (!params.starts_with("q=")) return true;
    params.remove_prefix(2);
    // q=0, q=0.0, q=0.000: refused; any other weight accepts.
    return params.find_first_not_of("0.") != std::string_view::npos;
  }
  return false;
}

bool compressibleType(std::string_view content_type) {
  const std::string type = lower(content_type);
  for (const char* prefix : {"application/json", "text/", "image/svg+xml", "application/javascript"}) {
    if (type.starts_with(prefix)) return true;
  }
  return false;
}

Encoding chooseEncoding(std::string_view header) {
  if (acceptsCoding(header, "br")) return Encoding::br;
  if (acceptsCoding(header, "gzip")) return Encoding::gzip;
  return Encoding::identity;
}

const char* encodingName(Encoding encoding) {
  switch (encoding) {
    case Encoding::br: return "br";
    case Encoding::gzip: return "gzip";
    case Encoding::identity: break;
  }
  return "";
}

std::optional<std::string> compress(std::string_view data, Encoding encoding) {
  if (encoding == Encoding::identity) return std::string(data);
  CompressStream stream(encoding);
  std::string out;
  if (!stream.write(data, true, out)) return std::nullopt;
  return out;
}

CompressStream::CompressStream(Encoding encoding) : encoding_(encoding) {
  if (encoding_ == Encoding::br) {
    brotli_ = BrotliEncoderCreateInstance(nullptr, nullptr, nullptr);
    ok_ = brotli_ && BrotliEncoderSetParameter(brotli_, BROTLI_PARAM_QUALITY, kBrotliQuality);
  } else {
    ok_ = deflateInit2(&stream_, kLevel, Z_DEFLATED, kGzipWindow, 8, Z_DEFAULT_STRATEGY) == Z_OK;
  }
}

CompressStream::~CompressStream() {
  if (brotli_) BrotliEncoderDestroyInstance(brotli_);
  else if (ok_) deflateEnd(&stream_);
}

bool CompressStream::write(std::string_view input, bool finish, std::string& out) {
  if (!ok_) return false;
  return encoding_ == Encoding::br ? writeBrotli(input, finish, out) : writeGzip(input, finish, out);
}

bool CompressStream::writeBrotli(std::string_view input, bool finish, std::string& out) {
  size_t available_in = input.size();
  const auto* next_in = reinterpret_cast<const uint8_t*>(input.data());
  // FLUSH per piece, as with gzip: each chunk of the export decodes on arrival.
  const BrotliEncoderOperation operation = finish ? BROTLI_OPERATION_FINISH : BROTLI_OPERATION_FLUSH;
  uint8_t buffer[16384];
  do {
    size_t available_out = sizeof buffer;
    uint8_t* next_out = buffer;
    if (!BrotliEncoderCompressStream(brotli_, operation, &available_in, &next_in, &available_out, &next_out, nullptr)) {
      ok_ = false;
      return false;
    }
    out.append(reinterpret_cast<const char*>(buffer), sizeof buffer - available_out);
  } while (available_in > 0 || BrotliEncoderHasMoreOutput(brotli_) ||
           (finish && !BrotliEncoderIsFinished(brotli_)));
  return true;
}

bool CompressStream::writeGzip(std::string_view input, bool finish, std::string& out) {
  stream_.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(input.data()));
  stream_.avail_in = static_cast<uInt>(input.size());
  char buffer[16384];
  // Z_SYNC_FLUSH per piece: each chunk of the export reaches the client decodable, not held in zlib's window.
  const int flush = finish ? Z_FINISH : Z_SYNC_FLUSH;
  int result = Z_OK;
  do {
    stream_.next_out = reinterpret_cast<Bytef*>(buffer);
    stream_.avail_out = sizeof buffer;
    result = deflate(&stream_, flush);
    if (result == Z_STREAM_ERROR) {
      ok_ = false;
      deflateEnd(&stream_);
      return false;
    }
    out.append(buffer, sizeof buffer - stream_.avail_out);
  } while (stream_.avail_out == 0 || (finish && result != Z_STREAM_END));
  return true;
}

}  // namespace rams::server
