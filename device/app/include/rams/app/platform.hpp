// What the portable application needs from the hardware (or from the host): a byte link to the
// gateway, a monotonic clock, a watchdog, two flash slots for settings and a way to reboot.
// Board layers (device/board/*) and the host simulated device (device/sim/device) implement it.
// Interfaces have protected destructors: nothing is ever deleted through them (no heap on the target).
#pragma once
#include <cstddef>
#include <cstdint>

namespace rams::app {

// Byte stream to the gateway (USB CDC on the board, USART1 in QEMU and for debugging, a pty on the host).
class ByteLink {
 public:
  // Queues up to `size` bytes; returns how many were taken (fewer when the transmit buffer is full).
  virtual size_t write(const uint8_t* data, size_t size) = 0;
  // Free space in the transmit buffer, bytes: the application only starts a frame that fits.
  virtual size_t writeSpace() const = 0;
  // Copies up to `capacity` received bytes; returns how many.
  virtual size_t read(uint8_t* data, size_t capacity) = 0;

 protected:
  ~ByteLink() = default;
};

// Two erasable flash regions (NOR semantics: erase sets every byte to 0xFF, programming only clears
// bits). A power cut may stop an erase or a program at any byte.
class SettingsFlash {
 public:
  static constexpr int kSlots = 2;
  virtual size_t slotSize() const = 0;
  virtual bool erase(int slot) = 0;
  virtual bool program(int slot, size_t offset, const uint8_t* data, size_t size) = 0;
  virtual bool read(int slot, size_t offset, uint8_t* data, size_t size) const = 0;

 protected:
  ~SettingsFlash() = default;
};

enum class ResetCause : uint8_t { power_on, watchdog, software, unknown };

class Platform {
 public:
  // Monotonic time since boot, µs.
  virtual uint64_t nowMicroseconds() = 0;
  virtual void kickWatchdog() = 0;
  // On the target this resets the chip and never returns; on the host the caller sees
  // Application::rebootRequested() and starts a fresh application.
  virtual void reboot() = 0;
  virtual ResetCause resetCause() const = 0;

 protected:
  ~Platform() = default;
};

}  // namespace rams::app
