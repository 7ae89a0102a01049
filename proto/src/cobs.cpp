#include "rams/proto/frame_codec.hpp"

namespace rams::proto {

// Consistent Overhead Byte Stuffing: each block is a code byte n (1..255) followed by n-1 non-zero bytes; a
// code below 0xFF stands for the data plus one zero (the zero after the last block is implied).
size_t cobsEncode(const uint8_t* data, size_t size, uint8_t* out, size_t capacity) {
  if (capacity == 0) return 0;
  size_t code_at = 0;
  size_t written = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < size; ++i) {
    if (data[i] != 0) {
      if (written == capacity) return 0;
      out[written++] = data[i];
      ++code;
    }
    if (data[i] == 0 || code == 0xFF) {
      out[code_at] = code;
      code = 1;
      const bool more_follows = data[i] == 0 || i + 1 < size;
      if (!more_follows) return written;  // a full block at the very end needs no closing code byte
      if (written == capacity) return 0;
      code_at = written++;
    }
  }
  out[code_at] = code;
  return written;
}

}  // namespace rams::proto
