// The F411 board's data-ready path on QEMU's Cortex-M4 (netduinoplus2): the flash vector table's
// EXTI0/EXTI1 entries (startup.cpp), the handlers' TIM2 timestamps, the lock-free queue and the SampleScheduler, with the
// interrupts at the times the chips would raise them. QEMU 7.2 has no GPIO model (and its EXTI ignores
// SWIER), so the test pends EXTI0/EXTI1 in the NVIC (ISPR) on a TIM2 schedule: the edge detection itself is
// the one part not exercised. Run with -icount shift=0 (deterministic time). Exit status (semihosting):
// 0 pass; 2 the active vector table does not send EXTI0/EXTI1 to this test's handlers; 3 wrong sample count; 4 a sample's time is not its gyro edge; 5 accelerometer
// age off; 6 the stop was not exactly one loss and one recovery; 7 samples with the stopped line alive
// or without it dead; 8 glitches or dropped edges.
#include <cstdint>

#include "../../device/board/stm32f4/usart_link.hpp"
#include "../../device/board/stm32f411/data_ready.hpp"
#include "rams/registers/semihosting.hpp"

extern "C" void EXTI0_IRQHandler();
extern "C" void EXTI1_IRQHandler();

namespace {
using namespace rams;
using app::DataReadySensor;

board::stm32f411::DataReadyLines g_lines;
board::Timer2 g_timer;

void pend(unsigned irq) { registers::reg(0xE000E200 + 4 * (irq / 32)) = 1u << (irq % 32); }

constexpr int kPeriods = 300;
constexpr int kAccelStopFrom = 100, kAccelStopTo = 150;  // periods without accelerometer edges
constexpr uint64_t kAccelOffsetUs = 300;                   // accelerometer edge 300 µs after the gyro's

[[noreturn]] void finish(uint32_t status) { registers::semihostingExit(status); }
}  // namespace

extern "C" void EXTI0_IRQHandler() { g_lines.onEdge(DataReadySensor::gyro, board::stm32f411::kGyroInt3Pin); }
extern "C" void EXTI1_IRQHandler() { g_lines.onEdge(DataReadySensor::accel, board::stm32f411::kAccelDrdyPin); }

int main() {
  g_timer.start(999, 1);  // QEMU's TIM2 counts 1 per ns: /1000 = the F411's 1 MHz
  g_lines.start();
  // The table the core uses (VTOR; 0 = flash aliased at address 0): entries 16 + IRQ number.
  const uint32_t table = registers::scb::vtor();
  if (registers::reg(table + 4 * (16 + registers::exti::irq_exti0)) != reinterpret_cast<uint32_t>(&EXTI0_IRQHandler) ||
      registers::reg(table + 4 * (16 + registers::exti::irq_exti1)) != reinterpret_cast<uint32_t>(&EXTI1_IRQHandler))
    finish(2);

  app::SampleScheduler scheduler;
  int samples = 0, dead = 0, wrong_state = 0;
  bool bad_time = false, bad_age = false;
  const uint64_t start_us = g_timer.nowMicroseconds() + 1000;
  for (int period = 0; period < kPeriods; ++period) {
    const uint64_t edge_us = start_us + 1000 * static_cast<uint64_t>(period);
    const bool accel_on = period < kAccelStopFrom || period >= kAccelStopTo;
    bool accel_pended = false;
    bool gyro_pended = false;
    // The main loop's work between edges: drain, ask the scheduler, sample.
    for (uint64_t now_us = g_timer.nowMicroseconds(); now_us < edge_us + 950; now_us = g_timer.nowMicroseconds()) {
      if (!gyro_pended && now_us >= edge_us) {
        pend(registers::exti::irq_exti0);
        gyro_pended = true;
      }
      if (accel_on && !accel_pended && now_us >= edge_us + kAccelOffsetUs) {
        pend(registers::exti::irq_exti1);
        accel_pended = true;
      }
      g_lines.drain(scheduler, now_us);
      app::SampleTiming timing;
      if (!scheduler.due(now_us, timing)) continue;
      ++samples;
      if (timing.on_timer || timing.time_us < edge_us || timing.time_us > edge_us + 20) bad_time = true;
      if (!timing.accel_alive) ++dead;
      // Dead once 5 ms passed since the last edge (period 99 + 300 µs: from period 105) until the third
      // edge after the restart (period 152 + 300 µs: alive again from period 153).
      const bool expect_dead = period >= kAccelStopFrom + 5 && period <= kAccelStopTo + 2;
      wrong_state += timing.accel_alive == expect_dead ? 1 : 0;
      // The latest conversion came 300 µs after the previous gyro edge: 700 µs old.
      if (timing.accel_alive && period > 0 && period < kAccelStopFrom &&
          (timing.accel_age_us < 690 || timing.accel_age_us > 720))
        bad_age = true;
    }
  }
  if (samples != kPeriods) finish(3);
  if (bad_time) finish(4);
  if (bad_age) finish(5);
  if (scheduler.losses(DataReadySensor::accel) != 1 || !scheduler.alive(DataReadySensor::accel) ||
      scheduler.losses(DataReadySensor::gyro) != 0)
    finish(6);
  if (wrong_state != 0 || dead != kAccelStopTo + 3 - (kAccelStopFrom + 5)) finish(7);
  if (scheduler.glitches(DataReadySensor::gyro) + scheduler.glitches(DataReadySensor::accel) != 0 ||
      g_lines.dropped() != 0 || scheduler.edges(DataReadySensor::gyro) != kPeriods)
    finish(8);
  finish(0);
}
