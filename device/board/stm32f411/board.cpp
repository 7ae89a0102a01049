// STM32F411 sensor board: 25 MHz crystal -> PLL -> 96 MHz SYSCLK and 48 MHz USB clock (APB1 48 MHz,
// APB2 96 MHz, 3 flash wait states, regulator scale 1), SPI1 to the ADXL355 (CS PA4) and BMI088
// (accelerometer CS PB0, gyroscope CS PB1), the byte link USB CDC-ACM on OTG_FS (PA11/PA12), USART1
// (PA9/PA10, 921600 Bd) as the link without a crystal (USB needs it) or when built with
// RAMS_F411_USART_LINK, USART2 (PA2) debug text, TIM2 at 1 MHz, the independent watchdog (4 s, longer
// than a 128 KiB sector erase), settings in flash
// sectors 6 and 7. Every wait on a hardware flag is bounded. Data-ready inputs (data_ready.hpp): BMI088
// gyroscope INT3 on PA0 (EXTI0) and ADXL355 DRDY on PA1 (EXTI1), rising edge, timestamped with TIM2.
#include <cstring>

#include "../stm32f4/usart_link.hpp"
#include "data_ready.hpp"
#include "rams/board/board.hpp"
#include "rams/registers/stm32f4.hpp"
#include "rams/usb/cdc_acm.hpp"
#include "usb_otg_fs.hpp"

#if !defined(RAMS_SERIAL_NUMBER) || !defined(RAMS_FIRMWARE_VERSION)
#error "the USB descriptors need RAMS_SERIAL_NUMBER and RAMS_FIRMWARE_VERSION (device/firmware/CMakeLists.txt)"
#endif

extern "C" uint8_t _settings_slot0[], _settings_slot1[];

namespace rams::board {
namespace {
using namespace registers;
constexpr uint32_t kWaitLimit = 1000000;  // polls before a hardware flag counts as stuck

template <class Condition>
bool waitFor(Condition condition, uint32_t limit = kWaitLimit) {
  for (uint32_t i = 0; i < limit; ++i)
    if (condition()) return true;
  return false;
}

struct Clocks {
  uint32_t sysclk_hz = 16000000, apb1_hz = 16000000, apb2_hz = 16000000;  // reset state: HSI 16 MHz
  bool usb = false;  // 48 MHz from the crystal: USB's ±0.25 % cannot be met by the HSI (±1 %)
};

// HSE 25 MHz (or HSI 16 MHz when the crystal does not start) / M -> 1 MHz VCO input, ×384 = 384 MHz,
// /P 4 = 96 MHz SYSCLK, /Q 8 = 48 MHz for USB (100 MHz SYSCLK has no integer Q giving 48 MHz).
Clocks setupClocks() {
  constexpr uint32_t kPllN = 384, kPllP = 4, kPllQ = 8;
  Clocks clocks;
  rcc::apb1enr() = rcc::apb1enr() | rcc::apb1_pwr;
  reg(base::pwr) = (reg(base::pwr) & ~(3u << 14)) | (3u << 14);  // VOS scale 1 (above 84 MHz)
  rcc::cr() = rcc::cr() | rcc::cr_hseon;
  const bool crystal = waitFor([] { return (rcc::cr() & rcc::cr_hserdy) != 0; }, 100000);
  const uint32_t m = crystal ? 25 : 16;
  rcc::pllcfgr() = m | kPllN << 6 | (kPllP / 2 - 1) << 16 | (crystal ? rcc::pllcfgr_src_hse : 0u) | kPllQ << 24;
  rcc::cr() = rcc::cr() | rcc::cr_pllon;
  if (!waitFor([] { return (rcc::cr() & rcc::cr_pllrdy) != 0; })) return clocks;  // stay on HSI 16 MHz
  // 3 wait states from 90 to 100 MHz at 2.7-3.6 V (RM0383 table 5), set before the clock rises.
  flash::acr() = flash::acr_latency_3ws | flash::acr_prften | flash::acr_icen | flash::acr_dcen;
  rcc::cfgr() = (rcc::cfgr() & ~0xFCF3u) | rcc::cfgr_ppre1_div2 | rcc::cfgr_sw_pll;
  if (!waitFor([] { return (rcc::cfgr() & rcc::cfgr_sws_mask) == rcc::cfgr_sws_pll; })) return clocks;
  clocks.sysclk_hz = 96000000;
  clocks.apb1_hz = 48000000;  // APB1 at most 50 MHz
  clocks.apb2_hz = 96000000;
  clocks.usb = crystal;
  return clocks;
}

class BoardPlatform final : public app::Platform {
 public:
  Timer2 timer;
  app::ResetCause cause = app::ResetCause::unknown;
  uint64_t nowMicroseconds() override { return timer.nowMicroseconds(); }
  void kickWatchdog() override { iwdg::kr() = iwdg::key_reload; }
  void reboot() override {
    asm volatile("dsb" ::: "memory");
    scb::aircr() = scb::aircr_sysreset;
    for (;;) {
    }
  }
  app::ResetCause resetCause() const override { return cause; }
};

class Spi1Bus final : public drivers::SpiBus {
 public:
  explicit Spi1Bus(Timer2& timer) : timer_(timer) {}
  bool transfer(drivers::ChipSelect chip, const uint8_t* transmit, uint8_t* receive, size_t size) override {
    select(chip, true);
    bool ok = true;
    for (size_t i = 0; i < size && ok; ++i) {
      ok = waitFor([] { return (spi::sr() & spi::sr_txe) != 0; }, 10000);
      if (!ok) break;
      spi::dr() = transmit[i];
      ok = waitFor([] { return (spi::sr() & spi::sr_rxne) != 0; }, 10000);
      if (ok) receive[i] = static_cast<uint8_t>(spi::dr());
    }
    waitFor([] { return (spi::sr() & spi::sr_bsy) == 0; }, 10000);
    select(chip, false);
    return ok;
  }
  void delayMicroseconds(uint32_t microseconds) override {
    const uint32_t start = timer_.count();
    while (timer_.count() - start < microseconds) {
    }
  }

 private:
  static void select(drivers::ChipSelect chip, bool active) {
    const gpio::Port& port = chip == drivers::ChipSelect::adxl355 ? gpio::a : gpio::b;
    const unsigned pin = chip == drivers::ChipSelect::adxl355 ? 4 : (chip == drivers::ChipSelect::bmi088_accel ? 0 : 1);
    if (active) {
      port.clear(pin);
    } else {
      port.set(pin);
    }
  }
  Timer2& timer_;
};

class InternalFlash final : public app::SettingsFlash {
 public:
  static constexpr size_t kSlotSize = 128 * 1024;
  size_t slotSize() const override { return kSlotSize; }
  bool erase(int slot) override {
    if (slot < 0 || slot >= kSlots || !unlock()) return false;
    flash::cr() = flash::cr_ser | (static_cast<uint32_t>(6 + slot) << flash::cr_snb_shift) | flash::cr_psize_x8;
    flash::cr() = flash::cr() | flash::cr_strt;
    const bool ok = finish(20000000);
    lock();
    return ok;
  }
  bool program(int slot, size_t offset, const uint8_t* data, size_t size) override {
    if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset || !unlock()) return false;
    volatile uint8_t* destination = base(slot) + offset;
    bool ok = true;
    for (size_t i = 0; i < size && ok; ++i) {
      flash::cr() = flash::cr_pg | flash::cr_psize_x8;
      destination[i] = data[i];
      ok = finish(100000);
    }
    lock();
    return ok;
  }
  bool read(int slot, size_t offset, uint8_t* data, size_t size) const override {
    if (slot < 0 || slot >= kSlots || offset > kSlotSize || size > kSlotSize - offset) return false;
    std::memcpy(data, base(slot) + offset, size);
    return true;
  }

 private:
  static uint8_t* base(int slot) { return slot == 0 ? _settings_slot0 : _settings_slot1; }
  static bool unlock() {
    if (flash::cr() & flash::cr_lock) {
      flash::keyr() = flash::key1;
      flash::keyr() = flash::key2;
    }
    flash::sr() = flash::sr_error_mask;  // clear old error flags (write 1 to clear)
    return (flash::cr() & flash::cr_lock) == 0;
  }
  static void lock() { flash::cr() = flash::cr_lock; }
  static bool finish(uint32_t limit) {
    const bool done = waitFor([] { return (flash::sr() & flash::sr_bsy) == 0; }, limit);
    return done && (flash::sr() & flash::sr_error_mask) == 0;
  }
};

UsartLink g_link(usart::usart1);
UsartLink g_debug(usart::usart2);
BoardPlatform g_platform;
UsbOtgFs g_usb_controller;
usb::CdcAcm g_usb(g_usb_controller, [] {
  usb::UsbIdentity identity;
  identity.serial_number = RAMS_SERIAL_NUMBER;
  identity.firmware_version = RAMS_FIRMWARE_VERSION;
  return identity;
}());
#ifdef RAMS_F411_USART_LINK
constexpr bool kUsbWanted = false;  // built for the USART1 link (debugging with a USB-serial adapter)
#else
constexpr bool kUsbWanted = true;
#endif
bool g_usb_link = false;  // the protocol runs on USB (else on USART1)
void waitMicroseconds(uint32_t microseconds) {
  const uint32_t start = g_platform.timer.count();
  while (g_platform.timer.count() - start < microseconds) {
  }
}
Spi1Bus g_spi(g_platform.timer);
InternalFlash g_flash;
stm32f411::DataReadyLines g_data_ready;
}  // namespace

void init() {
  const uint32_t csr = rcc::csr();
  g_platform.cause = (csr & rcc::csr_iwdgrstf) ? app::ResetCause::watchdog
                     : (csr & (1u << 28))      ? app::ResetCause::software
                     : (csr & (1u << 27))      ? app::ResetCause::power_on
                                               : app::ResetCause::unknown;
  rcc::csr() = rcc::csr() | rcc::csr_rmvf;
  // Watchdog first: LSI 32 kHz / 128 = 250 Hz, reload 1000 = 4 s.
  iwdg::kr() = iwdg::key_start;
  iwdg::kr() = iwdg::key_unlock;
  iwdg::pr() = 5;
  iwdg::rlr() = 1000;
  iwdg::kr() = iwdg::key_reload;

  const Clocks clocks = setupClocks();
  rcc::ahb1enr() = rcc::ahb1enr() | rcc::ahb1_gpioa | rcc::ahb1_gpiob;
  rcc::apb1enr() = rcc::apb1enr() | rcc::apb1_tim2 | rcc::apb1_usart2;
  rcc::apb2enr() = rcc::apb2enr() | rcc::apb2_usart1 | rcc::apb2_spi1;

  // TIM2 runs at 2 x APB1 when APB1 is divided (96 MHz), else at APB1: 1 MHz either way.
  const uint32_t timer_hz = clocks.apb1_hz == clocks.sysclk_hz ? clocks.apb1_hz : 2 * clocks.apb1_hz;
  g_platform.timer.start(timer_hz / 1000000 - 1, 1);

  gpio::a.setAlternate(9, 7);   // USART1 TX
  gpio::a.setAlternate(10, 7);  // USART1 RX
  gpio::a.setAlternate(2, 7);   // USART2 TX
  gpio::a.setAlternate(5, 5);   // SPI1 SCK
  gpio::a.setAlternate(6, 5);   // SPI1 MISO
  gpio::a.setAlternate(7, 5);   // SPI1 MOSI
  gpio::a.set(4);
  gpio::b.set(0);
  gpio::b.set(1);
  gpio::a.setMode(4, 1);
  gpio::b.setMode(0, 1);
  gpio::b.setMode(1, 1);
  // Mode 0, master, software NSS, 96 MHz / 16 = 6 MHz (both chips allow 10 MHz; 1 MHz if the PLL fails).
  spi::cr1() = spi::cr1_mstr | spi::cr1_br_div16 | spi::cr1_ssm | spi::cr1_ssi | spi::cr1_spe;

  g_link.start(clocks.apb2_hz, 921600, true);  // BRR 104: 923 kBd, +0.16 %
  g_debug.start(clocks.apb1_hz, 115200, false);
  enableIrq(usart::irq_usart1);
  g_usb_link = kUsbWanted && clocks.usb && g_usb_controller.start(g_usb.device(), waitMicroseconds);
  // 10 kHz wake-up tick for the idle loop (QEMU's SysTick runs at the F405's 168 MHz).
  systick::load() = clocks.sysclk_hz / 10000 - 1;
  systick::val() = 0;
  systick::ctrl() = systick::ctrl_enable | systick::ctrl_tickint | systick::ctrl_cpu_clock;
  g_data_ready.start();
}

app::Platform& platform() { return g_platform; }
app::ByteLink& link() {
  if (g_usb_link) return g_usb;
  return g_link;
}
drivers::SpiBus& spiBus() { return g_spi; }
app::SettingsFlash& settingsFlash() { return g_flash; }
void pollTransmit() {
  if (g_usb_link) {
    UsbOtgFs::InterruptMask masked;  // CdcAcm::poll() must not race the USB events
    g_usb.poll();
  }
  g_link.pollTransmit();
  g_debug.pollTransmit();
}
bool takeLinkOpened() {
  if (!g_usb_link) return false;
  UsbOtgFs::InterruptMask masked;  // the OTG_FS interrupt sets the flag this clears
  return g_usb.takeHostOpened();
}
uint32_t timerCount() { return tim2::cnt(); }
void debugWrite(const char* text) { g_debug.write(reinterpret_cast<const uint8_t*>(text), std::strlen(text)); }
const char* name() { return "stm32f411"; }
void beforeSample(uint64_t) {}
bool hasDataReadyLines() { return true; }
void drainDataReady(app::SampleScheduler& scheduler, uint64_t now_us) { g_data_ready.drain(scheduler, now_us); }

}  // namespace rams::board

extern "C" void SysTick_Handler() {}  // only wakes the idle loop
extern "C" void USART1_IRQHandler() { rams::board::g_link.onInterrupt(); }
extern "C" void OTG_FS_IRQHandler() { rams::board::g_usb_controller.onInterrupt(); }
extern "C" void EXTI0_IRQHandler() {
  rams::board::g_data_ready.onEdge(rams::app::DataReadySensor::gyro, rams::board::stm32f411::kGyroInt3Pin);
}
extern "C" void EXTI1_IRQHandler() {
  rams::board::g_data_ready.onEdge(rams::app::DataReadySensor::accel, rams::board::stm32f411::kAccelDrdyPin);
}
