// QEMU netduinoplus2 (STM32F405) board layer: no clock setup (QEMU's RCC is a stub whose ready flags
// never set), USART1 is the protocol link and USART2 debug text, TIM2 counts 1 per ns of virtual time,
// the sensors are the register-level chip models on a simulated SPI bus fed by rams::sim in float,
// settings live in RAM (QEMU's flash interface is a stub: they survive a reboot command but not a
// restart of QEMU).
#include <cstring>

#include "../../board/stm32f4/usart_link.hpp"
#include "rams/board/board.hpp"
#include "rams/sim/ground_test.hpp"
#include "rams/app/sample_scheduler.hpp"
#include "rams/sim/sensor_feed.hpp"
#include "rams/drivers/models/simulated_bus.hpp"
#include "rams/registers/stm32f4.hpp"
#include "rams/registers/semihosting.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::board {
namespace {
using namespace registers;

class QemuPlatform final : public app::Platform {
 public:
  Timer2 timer;
  uint64_t nowMicroseconds() override { return timer.nowMicroseconds(); }
  void kickWatchdog() override { iwdg::kr() = iwdg::key_reload; }
  void reboot() override {
#ifdef RAMS_SEMIHOSTING
    semihostingExit(0);  // test build: the reboot command ends the QEMU run with status 0
#endif
    asm volatile("dsb" ::: "memory");
    scb::aircr() = scb::aircr_sysreset;
    for (;;) {
    }
  }
  app::ResetCause resetCause() const override { return app::ResetCause::power_on; }
};

// Survive a SYSRESETREQ reboot: outside .bss, so the startup code does not clear them. Only plain
// bytes live there; an object with a vtable would lose its vtable pointer (.noinit is never loaded).
constexpr size_t kRamSlotSize = 1024;
__attribute__((section(".noinit"))) uint8_t g_slots[app::SettingsFlash::kSlots][kRamSlotSize];
__attribute__((section(".noinit"))) uint32_t g_slots_formatted;

class RamFlash final : public app::SettingsFlash {
 public:
  static constexpr size_t kSlotSize = kRamSlotSize;
  size_t slotSize() const override { return kSlotSize; }
  bool erase(int slot) override {
    if (slot < 0 || slot >= kSlots) return false;
    std::memset(slots_[slot], 0xFF, kSlotSize);
    return true;
  }
  bool program(int slot, size_t offset, const uint8_t* data, size_t size) override {
    if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset) return false;
    for (size_t i = 0; i < size; ++i) slots_[slot][offset + i] &= data[i];
    return true;
  }
  // QEMU starts with RAM zeroed: erase both slots once per power-on (not after a reboot command).
  void formatAfterPowerOn() {
    if (g_slots_formatted == kFormattedMagic) return;
    erase(0);
    erase(1);
    g_slots_formatted = kFormattedMagic;
  }
  bool read(int slot, size_t offset, uint8_t* data, size_t size) const override {
    if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset) return false;
    std::memcpy(data, slots_[slot] + offset, size);
    return true;
  }

 private:
  static constexpr uint32_t kFormattedMagic = 0x464D5452;
  uint8_t (&slots_)[kSlots][kSlotSize] = g_slots;
};

UsartLink g_link(usart::usart1);
UsartLink g_debug(usart::usart2);
QemuPlatform g_platform;
RamFlash g_flash;
drivers::models::SimulatedSpiBus g_bus;
sim::SensorFeed g_feed(g_bus, sim::groundTestProfile());
}  // namespace

void init() {
  rcc::apb1enr() = rcc::apb1enr() | rcc::apb1_tim2 | rcc::apb1_usart2;
  rcc::apb2enr() = rcc::apb2enr() | rcc::apb2_usart1;
  g_platform.timer.start(0, 1000);  // 1 GHz virtual: one tick per ns
  g_link.start(16000000, 115200, true);
  g_debug.start(16000000, 115200, false);
  enableIrq(usart::irq_usart1);
#ifndef RAMS_FREE_RUNNING
  // 4 kHz wake-up tick for the idle loop (QEMU's SysTick runs at the F405's 168 MHz). Not in the
  // free-running test image, which never idles: without -icount a loaded host can otherwise spend
  // all its time delivering ticks (seen as an endless SysTick tail-chain).
  systick::load() = 168000000 / 4000 - 1;
  systick::val() = 0;
  systick::ctrl() = systick::ctrl_enable | systick::ctrl_tickint | systick::ctrl_cpu_clock;
#endif
  g_flash.formatAfterPowerOn();
}

app::Platform& platform() { return g_platform; }
app::ByteLink& link() { return g_link; }
drivers::SpiBus& spiBus() { return g_bus; }
app::SettingsFlash& settingsFlash() { return g_flash; }
void pollTransmit() {
  g_link.pollTransmit();
  g_debug.pollTransmit();
}
bool takeLinkOpened() { return false; }  // a USART has no "port opened" signal
uint32_t timerCount() { return tim2::cnt(); }
void debugWrite(const char* text) {
  g_debug.write(reinterpret_cast<const uint8_t*>(text), std::strlen(text));
  g_debug.pollTransmit();
}
const char* name() { return "qemu-netduinoplus2"; }
void beforeSample(uint64_t now_us) { g_feed.step(now_us); }
// QEMU has no EXTI model to attach the sensors' data-ready lines to: main() samples on TIM2.
bool hasDataReadyLines() { return false; }
void drainDataReady(app::SampleScheduler&, uint64_t) {}

}  // namespace rams::board

extern "C" void SysTick_Handler() {}  // only wakes the idle loop
extern "C" void USART1_IRQHandler() { rams::board::g_link.onInterrupt(); }
