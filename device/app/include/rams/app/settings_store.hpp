// Settings in flash, power-cut safe: two slots, each holding one record
//   [payload][header: magic, sequence, length, CRC-32C of payload]
// written payload first and header last, always into the slot that does NOT hold the newest valid
// record. A cut during erase or programming leaves that slot invalid and the other one intact; load()
// takes the valid record with the highest sequence.
#pragma once
#include <cstddef>
#include <cstdint>

#include "rams/app/platform.hpp"
#include "rams/app/settings.hpp"

namespace rams::app {

enum class LoadResult : uint8_t {
  loaded,   // a valid record was found
  empty,    // both slots erased (first boot): defaults in use
  corrupt,  // at least one slot held something, but no valid record: defaults in use
};

class SettingsStore {
 public:
  static constexpr uint32_t kMagic = 0x53534D52;  // "RMSS"
  explicit SettingsStore(SettingsFlash& flash) : flash_(flash) {}
  LoadResult load(Settings& settings);
  // Writes a new record; false when the flash reported an error (the previous record then still loads).
  bool save(const Settings& settings);
  uint32_t sequence() const { return sequence_; }

 private:
  struct Header {
    uint32_t magic;
    uint32_t sequence;
    uint32_t length;
    uint32_t crc;
  };
  bool readRecord(int slot, Header& header, Settings& settings) const;
  bool readRecord(int slot, size_t size, uint32_t version, Header& header, Settings& settings) const;
  SettingsFlash& flash_;
  uint32_t sequence_ = 0;  // of the newest valid record, 0 = none
  int newest_slot_ = -1;
};

}  // namespace rams::app
