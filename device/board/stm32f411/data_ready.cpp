// STM32F411 data-ready lines: pin, SYSCFG, EXTI and NVIC set-up, and the main loop's drain (data_ready.hpp).
#include "data_ready.hpp"

namespace rams::board::stm32f411 {

void DataReadyLines::start() {
  using namespace registers;
  rcc::apb2enr() = rcc::apb2enr() | rcc::apb2_syscfg;
  const unsigned pins[] = {kGyroInt3Pin, kAccelDrdyPin};
  for (unsigned pin : pins) {
    gpio::a.setMode(pin, 0);
    gpio::a.pupdr() = (gpio::a.pupdr() & ~(3u << (2 * pin))) | (2u << (2 * pin));
    const unsigned shift = 4 * (pin % 4);
    syscfg::exticr(pin) = (syscfg::exticr(pin) & ~(0xFu << shift)) | (syscfg::port_a << shift);
    exti::ftsr() = exti::ftsr() & ~(1u << pin);
    exti::rtsr() = exti::rtsr() | (1u << pin);
    exti::pr() = 1u << pin;
  }
  setIrqPriority(exti::irq_exti0, 0);
  setIrqPriority(exti::irq_exti1, 0);
  exti::imr() = exti::imr() | (1u << kGyroInt3Pin) | (1u << kAccelDrdyPin);
  enableIrq(exti::irq_exti0);
  enableIrq(exti::irq_exti1);
}

void DataReadyLines::drain(app::SampleScheduler& scheduler, uint64_t now_us) {
  queue_.drainInto(scheduler, now_us, registers::tim2::cnt(), 1);
}

}  // namespace rams::board::stm32f411
