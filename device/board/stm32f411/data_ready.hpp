// STM32F411 data-ready inputs: BMI088 gyroscope INT3 on PA0 (EXTI0, IRQ 6) and ADXL355 DRDY on PA1
// (EXTI1, IRQ 7), both push-pull active high from the chips (the drivers configure that), rising edge.
// The pins clash with nothing the board uses: SPI1 PA5-PA7, chip selects PA4/PB0/PB1, USART1 PA9/PA10,
// USART2 PA2/PA3, USB OTG_FS PA11/PA12, SWD PA13/PA14. The BMI088 accelerometer's INT1 is configured by
// the driver but not taken to an EXTI line: the application samples the ADXL355, not that accelerometer.
//
// Each handler latches the TIM2 count first (1 tick per µs), clears its pending bit and pushes the count
// into a lock-free queue the main loop drains into the SampleScheduler. Both handlers have one NVIC
// priority, so they never preempt each other (the queue's single producer). The edge's timestamp is late
// by the interrupt entry (~12 cycles) plus any handler of equal priority running at that moment (USART1,
// OTG_FS: a few µs at most). While a flash erase stalls the core (settings save, 1-2 s) an edge stays
// pending in EXTI and its handler runs, timestamping it, as soon as the erase ends: a stall is a gap in
// the samples (sample_overrun), not a dead line.
//
// EXTI0_IRQHandler / EXTI1_IRQHandler are in the flash vector table (startup.cpp, weak): the user of this
// class defines them to call onEdge().
#pragma once
#include <cstdint>

#include "rams/app/data_ready_queue.hpp"
#include "rams/app/sample_scheduler.hpp"
#include "rams/registers/stm32f4.hpp"

namespace rams::board::stm32f411 {

inline constexpr unsigned kGyroInt3Pin = 0;   // PA0 -> EXTI0
inline constexpr unsigned kAccelDrdyPin = 1;  // PA1 -> EXTI1

class DataReadyLines {
 public:
  // Inputs with pull-down (an unconnected line stays low: no edges, so it is reported dead, not noisy),
  // SYSCFG routing to port A, rising edge only, then the NVIC.
  void start();
  // Interrupt side: one edge on `line` (inline: the TIM2 latch is the first thing the handler does).
  void onEdge(app::DataReadySensor sensor, unsigned line) {
    const uint32_t count = registers::tim2::cnt();
    registers::exti::pr() = 1u << line;
    queue_.push(sensor, count);
  }
  // Main-loop side: the edges since the last call into `scheduler` (bounded work).
  void drain(app::SampleScheduler& scheduler, uint64_t now_us);
  uint32_t dropped() const { return queue_.dropped(); }

 private:
  app::DataReadyQueue<32> queue_;
};

}  // namespace rams::board::stm32f411
