// Fixed-capacity single-producer single-consumer byte queue; safe between one interrupt handler and
// the main loop on a Cortex-M (aligned 32-bit index stores are atomic, each side writes only its own).
#pragma once
#include <cstddef>
#include <cstdint>

namespace rams::app {

template <size_t Capacity>
class ByteRing {
  static_assert((Capacity & (Capacity - 1)) == 0, "capacity must be a power of two");

 public:
  bool push(uint8_t byte) {
    const uint32_t head = head_;
    if (head - tail_ == Capacity) return false;
    buffer_[head % Capacity] = byte;
    asm_barrier();
    head_ = head + 1;
    return true;
  }
  bool pop(uint8_t& byte) {
    const uint32_t tail = tail_;
    if (head_ == tail) return false;
    byte = buffer_[tail % Capacity];
    asm_barrier();
    tail_ = tail + 1;
    return true;
  }
  // Pushes bytes until the ring is full; returns how many were taken.
  size_t write(const uint8_t* data, size_t count) {
    size_t written = 0;
    while (written < count && push(data[written])) ++written;
    return written;
  }
  // Pops up to `capacity` bytes; returns how many.
  size_t read(uint8_t* data, size_t capacity) {
    size_t count = 0;
    while (count < capacity && pop(data[count])) ++count;
    return count;
  }
  size_t size() const { return head_ - tail_; }
  size_t space() const { return Capacity - size(); }

 private:
  static void asm_barrier() { __asm__ volatile("" ::: "memory"); }
  uint8_t buffer_[Capacity] = {};
  volatile uint32_t head_ = 0;
  volatile uint32_t tail_ = 0;
};

}  // namespace rams::app
