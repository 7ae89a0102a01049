// CRC-32C, table driven. The firmware uses one 256-entry table (1 KiB of flash; the link carries at most
// ~100 kB/s, so a lookup per byte is plenty). The host adds seven derived tables (slicing-by-8, 8 KiB) and
// processes 8 bytes per step: about 4x faster, which the gateway's 200 MB/s decoder goal needs.
#include <array>

#include "rams/proto/frame_codec.hpp"

#if !defined(__arm__)
#define RAMS_PROTO_CRC_SLICING_BY_8 1
#endif

namespace rams::proto {
namespace {

constexpr uint32_t kReflectedPolynomial = 0x82F63B78u;  // 0x1EDC6F41 bit-reversed

using Table = std::array<uint32_t, 256>;

constexpr Table makeByteTable() {
  Table table{};
  for (uint32_t i = 0; i < 256; ++i) {
    uint32_t crc = i;
    for (int bit = 0; bit < 8; ++bit) crc = (crc & 1u) ? (crc >> 1) ^ kReflectedPolynomial : crc >> 1;
    table[i] = crc;
  }
  return table;
}

constexpr Table kByteTable = makeByteTable();

#if RAMS_PROTO_CRC_SLICING_BY_8
// kSlices[k][i]: CRC of byte i followed by k+1 zero bytes.
constexpr std::array<Table, 7> makeSlices() {
  std::array<Table, 7> slices{};
  for (size_t i = 0; i < 256; ++i) {
    uint32_t crc = kByteTable[i];
    for (size_t k = 0; k < 7; ++k) {
      crc = (crc >> 8) ^ kByteTable[crc & 0xFFu];
      slices[k][i] = crc;
    }
  }
  return slices;
}

constexpr std::array<Table, 7> kSlices = makeSlices();

uint32_t loadLittleEndian32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}
#endif

}  // namespace

uint32_t crc32c(const uint8_t* data, size_t size) {
  uint32_t crc = 0xFFFFFFFFu;
  size_t i = 0;
#if RAMS_PROTO_CRC_SLICING_BY_8
  for (; i + 8 <= size; i += 8) {
    const uint32_t low = loadLittleEndian32(data + i) ^ crc;
    const uint32_t high = loadLittleEndian32(data + i + 4);
    crc = kSlices[6][low & 0xFFu] ^ kSlices[5][(low >> 8) & 0xFFu] ^ kSlices[4][(low >> 16) & 0xFFu] ^
          kSlices[3][low >> 24] ^ kSlices[2][high & 0xFFu] ^ kSlices[1][(high >> 8) & 0xFFu] ^
          kSlices[0][(high >> 16) & 0xFFu] ^ kByteTable[high >> 24];
  }
#endif
  for (; i < size; ++i) crc = kByteTable[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFu;
}

}  // namespace rams::proto
