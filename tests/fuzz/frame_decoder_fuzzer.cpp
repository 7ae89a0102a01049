// libFuzzer target: arbitrary bytes into the frame decoder, in chunk sizes chosen by the input.
// First input byte: bits 0..5 chunk size - 1; bit 7 set = the rest is the content of one raw frame (header +
// payload), which gets a valid CRC and COBS here, so payload parsing is fuzzed behind the CRC as well.
// Checks beyond "no crash": every delimited segment is accounted for by exactly one counter, every delivered
// frame's payload decodes, and re-encoding a decoded message decodes to the same message.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "rams/host/codec.hpp"

namespace {

void require(bool condition) {
  if (!condition) __builtin_trap();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace rams::proto;
  if (size == 0) return 0;
  const size_t chunk = 1 + (data[0] & 0x3Fu);
  const bool raw_frame = (data[0] & 0x80u) != 0;
  ++data;
  --size;
  std::vector<uint8_t> framed;
  if (raw_frame) {
    if (size + kCrcSize > kMaxRawFrameSize) return 0;
    std::vector<uint8_t> raw(data, data + size);
    const uint32_t crc = crc32c(raw.data(), raw.size());
    for (size_t i = 0; i < kCrcSize; ++i) raw.push_back(static_cast<uint8_t>(crc >> (8 * i)));
    framed.resize(kMaxFrameSize);
    framed.resize(cobsEncode(raw.data(), raw.size(), framed.data(), framed.size()));
    framed.push_back(0);
    data = framed.data();
    size = framed.size();
  }

  FrameDecoder decoder;
  uint64_t delivered = 0;
  for (size_t at = 0; at < size; at += chunk) {
    const size_t n = chunk < size - at ? chunk : size - at;
    decoder.feed(data + at, n, [&](const DecodedFrame& frame) {
      ++delivered;
      const rams::host::Frame decoded = rams::host::toFrame(frame);  // throws (= crash) if the decoder let a bad payload by
      const std::vector<uint8_t> again = rams::host::encodeFrame(decoded.header, decoded.message);
      rams::host::StreamDecoder check;
      const std::vector<rams::host::Frame> round = check.feed(again);
      require(round.size() == 1);
      require(round[0].message == decoded.message);
      require(rams::host::encodeFrame(round[0].header, round[0].message) == again);
    });
  }

  size_t segments = 0;  // non-empty runs that ended in a delimiter
  size_t completed_bytes = 0;
  size_t run = 0;
  for (size_t i = 0; i < size; ++i) {
    if (data[i] == 0) {
      if (run > 0) ++segments;
      completed_bytes += run;
      run = 0;
    } else {
      ++run;
    }
  }
  const DecoderStats& s = decoder.stats();
  require(s.frames == delivered);
  require(s.frames + s.crc_errors + s.oversize + s.unknown_type + s.malformed + s.bad_version + s.cobs_errors +
              s.runts ==
          segments);
  require(s.dropped_bytes <= completed_bytes);
  return 0;
}
