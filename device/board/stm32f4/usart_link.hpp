// USART byte link shared by the STM32F4 boards: receive by interrupt into a ring, transmit from a ring
// drained in the main loop (polling TXE), so a slow line never blocks the 1 kHz loop.
#pragma once
#include "rams/app/byte_ring.hpp"
#include "rams/app/platform.hpp"
#include "rams/registers/stm32f4.hpp"

namespace rams::board {

class UsartLink final : public app::ByteLink {
 public:
  explicit UsartLink(registers::usart::Port port) : port_(port) {}
  // 8N1 at `baud` from a peripheral clock of `clock_hz`; enables the receive interrupt when asked.
  void start(uint32_t clock_hz, uint32_t baud, bool receive_interrupt);
  size_t write(const uint8_t* data, size_t size) override { return transmit_.write(data, size); }
  size_t writeSpace() const override { return transmit_.space(); }
  size_t read(uint8_t* data, size_t capacity) override { return receive_.read(data, capacity); }
  void pollTransmit();
  void onInterrupt();
  uint32_t overruns() const { return overruns_; }

 private:
  registers::usart::Port port_;
  app::ByteRing<4096> transmit_;
  app::ByteRing<512> receive_;
  volatile uint32_t overruns_ = 0;
};

// TIM2 as a free-running 32-bit counter with `prescaler`; nowMicroseconds() extends it to 64 bits
// (it must be called at least once per counter wrap: the main loop calls it every millisecond).
class Timer2 {
 public:
  void start(uint32_t prescaler, uint32_t ticks_per_microsecond);
  uint32_t count() const { return registers::tim2::cnt(); }
  uint64_t nowMicroseconds();

 private:
  uint32_t ticks_per_microsecond_ = 1;
  uint32_t last_count_ = 0;
  uint64_t ticks_ = 0;
};

}  // namespace rams::board
