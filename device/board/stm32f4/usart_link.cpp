#include "usart_link.hpp"

namespace rams::board {
using namespace registers;

void UsartLink::start(uint32_t clock_hz, uint32_t baud, bool receive_interrupt) {
  port_.brr() = (clock_hz + baud / 2) / baud;  // oversampling by 16: BRR = f / baud
  port_.cr1() = usart::cr1_ue | usart::cr1_te | usart::cr1_re | (receive_interrupt ? usart::cr1_rxneie : 0u);
}

void UsartLink::pollTransmit() {
  uint8_t byte;
  // Bounded: at most the ring's content per call.
  for (size_t budget = transmit_.size(); budget > 0 && (port_.sr() & usart::sr_txe); --budget) {
    if (!transmit_.pop(byte)) break;
    port_.dr() = byte;
  }
}

void UsartLink::onInterrupt() {
  const uint32_t status = port_.sr();
  if (status & (usart::sr_rxne | usart::sr_ore)) {
    const uint8_t byte = static_cast<uint8_t>(port_.dr());  // reading DR also clears ORE
    if ((status & usart::sr_ore) || !receive_.push(byte)) overruns_ = overruns_ + 1;
  }
}

void Timer2::start(uint32_t prescaler, uint32_t ticks_per_microsecond) {
  ticks_per_microsecond_ = ticks_per_microsecond;
  tim2::psc() = prescaler;
  tim2::arr() = 0xFFFFFFFFu;
  tim2::egr() = tim2::egr_ug;  // load the prescaler now
  tim2::cr1() = tim2::cr1_cen;
  last_count_ = tim2::cnt();
}

uint64_t Timer2::nowMicroseconds() {
  const uint32_t count = tim2::cnt();
  ticks_ += count - last_count_;  // unsigned difference handles the wrap
  last_count_ = count;
  return ticks_ / ticks_per_microsecond_;
}

}  // namespace rams::board
