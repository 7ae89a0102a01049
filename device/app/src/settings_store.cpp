#include "rams/app/settings_store.hpp"

#include <cstring>

#include "rams/proto/frame_codec.hpp"

namespace rams::app {
namespace {
constexpr size_t kPayloadOffset = 0;
constexpr size_t headerOffset(size_t payload_size) { return (payload_size + 15) & ~size_t{15}; }
constexpr size_t kHeaderOffset = headerOffset(sizeof(Settings));

bool isErased(const uint8_t* data, size_t size) {
  for (size_t i = 0; i < size; ++i)
    if (data[i] != 0xFF) return false;
  return true;
}
}  // namespace

// A record of the current layout, or one a firmware with layout version 1 wrote (a firmware update must not
// lose the calibrated axis and zero): its bytes are the prefix of Settings, the rest keeps the defaults.
bool SettingsStore::readRecord(int slot, Header& header, Settings& settings) const {
  return readRecord(slot, sizeof(Settings), Settings::kLayoutVersion, header, settings) ||
         readRecord(slot, kSettingsVersion1Size, 1, header, settings);
}

bool SettingsStore::readRecord(int slot, size_t size, uint32_t version, Header& header, Settings& settings) const {
  uint8_t header_bytes[sizeof(Header)];
  if (!flash_.read(slot, headerOffset(size), header_bytes, sizeof header_bytes)) return false;
  std::memcpy(&header, header_bytes, sizeof header);
  if (header.magic != kMagic || header.length != size) return false;
  uint8_t payload[sizeof(Settings)];
  if (!flash_.read(slot, kPayloadOffset, payload, size)) return false;
  if (proto::crc32c(payload, size) != header.crc) return false;
  Settings candidate;
  std::memcpy(&candidate, payload, size);
  if (candidate.layout_version != version) return false;
  candidate.layout_version = Settings::kLayoutVersion;
  settings = candidate;
  return true;
}

LoadResult SettingsStore::load(Settings& settings) {
  sequence_ = 0;
  newest_slot_ = -1;
  bool anything_written = false;
  for (int slot = 0; slot < SettingsFlash::kSlots; ++slot) {
    Header header{};
    Settings candidate;
    if (readRecord(slot, header, candidate)) {
      if (newest_slot_ < 0 || static_cast<int32_t>(header.sequence - sequence_) > 0) {
        sequence_ = header.sequence;
        newest_slot_ = slot;
        settings = candidate;
      }
      continue;
    }
    uint8_t probe[sizeof(Header)];
    if (flash_.read(slot, kHeaderOffset, probe, sizeof probe) && !isErased(probe, sizeof probe))
      anything_written = true;
    if (flash_.read(slot, kPayloadOffset, probe, sizeof probe) && !isErased(probe, sizeof probe))
      anything_written = true;
  }
  if (newest_slot_ >= 0) return LoadResult::loaded;
  settings = Settings{};
  return anything_written ? LoadResult::corrupt : LoadResult::empty;
}

bool SettingsStore::save(const Settings& settings) {
  static_assert(kHeaderOffset + sizeof(Header) <= 1024, "settings record must stay small");
  if (flash_.slotSize() < kHeaderOffset + sizeof(Header)) return false;
  const int target = newest_slot_ == 0 ? 1 : 0;
  uint8_t payload[sizeof(Settings)];
  std::memcpy(payload, &settings, sizeof payload);
  const Header header{kMagic, sequence_ + 1, static_cast<uint32_t>(sizeof(Settings)),
                      proto::crc32c(payload, sizeof payload)};
  uint8_t header_bytes[sizeof(Header)];
  std::memcpy(header_bytes, &header, sizeof header);
  if (!flash_.erase(target)) return false;
  if (!flash_.program(target, kPayloadOffset, payload, sizeof payload)) return false;
  if (!flash_.program(target, kHeaderOffset, header_bytes, sizeof header_bytes)) return false;
  // Verify what the flash now holds before calling the new record current.
  Header check{};
  Settings read_back;
  if (!readRecord(target, check, read_back) || check.sequence != header.sequence) return false;
  sequence_ = header.sequence;
  newest_slot_ = target;
  return true;
}

}  // namespace rams::app
