// NOR flash with two slots that can lose power after a given number of byte operations (an erase
// or program stops half-way, leaving the bytes it had not reached yet untouched).
#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <limits>

#include "rams/app/platform.hpp"

namespace rams::test {

class FakeFlash final : public app::SettingsFlash {
 public:
  static constexpr size_t kSlotSize = 2048;
  FakeFlash() {
    for (auto& slot : slots_) slot.fill(0xFF);
  }
  size_t slotSize() const override { return kSlotSize; }
  bool erase(int slot) override {
    if (!valid(slot, 0, kSlotSize)) return false;
    for (size_t i = 0; i < kSlotSize; ++i) {
      if (!spend()) return false;
      slots_[slot][i] = 0xFF;
    }
    return true;
  }
  bool program(int slot, size_t offset, const uint8_t* data, size_t size) override {
    if (!valid(slot, offset, size)) return false;
    for (size_t i = 0; i < size; ++i) {
      if (!spend()) return false;
      slots_[slot][offset + i] &= data[i];  // programming can only clear bits
    }
    return true;
  }
  bool read(int slot, size_t offset, uint8_t* data, size_t size) const override {
    if (!valid(slot, offset, size)) return false;
    std::memcpy(data, slots_[slot].data() + offset, size);
    return true;
  }
  // Power fails after `operations` more byte operations; every later operation fails too.
  void cutPowerAfter(uint64_t operations) { budget_ = operations; }
  void restorePower() { budget_ = std::numeric_limits<uint64_t>::max(); }
  uint64_t operations() const { return operations_; }
  void corrupt(int slot, size_t offset) { slots_[slot][offset] ^= 0x01; }

 private:
  static bool valid(int slot, size_t offset, size_t size) {
    return slot >= 0 && slot < kSlots && offset <= kSlotSize && size <= kSlotSize - offset;
  }
  bool spend() {
    if (budget_ == 0) return false;
    --budget_;
    ++operations_;
    return true;
  }
  std::array<std::array<uint8_t, kSlotSize>, kSlots> slots_{};
  uint64_t budget_ = std::numeric_limits<uint64_t>::max();
  uint64_t operations_ = 0;
};

}  // namespace rams::test
