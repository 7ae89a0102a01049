// STM32F4 (F405/F411) register definitions written for RAMS from the reference manuals (RM0090, RM0383):
// only the blocks and bits the firmware uses. No vendor headers are available or wanted.
#pragma once
#include <cstdint>

namespace rams::registers {

// A memory-mapped 32-bit register at a fixed address.
inline volatile uint32_t& reg(uint32_t address) { return *reinterpret_cast<volatile uint32_t*>(address); }

namespace base {
inline constexpr uint32_t tim2 = 0x40000000;
inline constexpr uint32_t usart2 = 0x40004400;
inline constexpr uint32_t iwdg = 0x40003000;
inline constexpr uint32_t pwr = 0x40007000;
inline constexpr uint32_t usart1 = 0x40011000;
inline constexpr uint32_t spi1 = 0x40013000;
inline constexpr uint32_t gpioa = 0x40020000;
inline constexpr uint32_t gpiob = 0x40020400;
inline constexpr uint32_t rcc = 0x40023800;
inline constexpr uint32_t flash = 0x40023C00;
inline constexpr uint32_t otg_fs = 0x50000000;
inline constexpr uint32_t systick = 0xE000E010;
inline constexpr uint32_t nvic_iser = 0xE000E100;
inline constexpr uint32_t scb = 0xE000ED00;
}  // namespace base

namespace rcc {
inline volatile uint32_t& cr() { return reg(base::rcc + 0x00); }
inline volatile uint32_t& pllcfgr() { return reg(base::rcc + 0x04); }
inline volatile uint32_t& cfgr() { return reg(base::rcc + 0x08); }
inline volatile uint32_t& csr() { return reg(base::rcc + 0x74); }
inline volatile uint32_t& ahb1enr() { return reg(base::rcc + 0x30); }
inline volatile uint32_t& ahb2enr() { return reg(base::rcc + 0x34); }
inline volatile uint32_t& apb1enr() { return reg(base::rcc + 0x40); }
inline volatile uint32_t& apb2enr() { return reg(base::rcc + 0x44); }
inline constexpr uint32_t cr_hseon = 1u << 16, cr_hserdy = 1u << 17, cr_pllon = 1u << 24, cr_pllrdy = 1u << 25;
inline constexpr uint32_t cfgr_sw_pll = 2u, cfgr_sws_mask = 3u << 2, cfgr_sws_pll = 2u << 2;
inline constexpr uint32_t cfgr_ppre1_div2 = 4u << 10;  // APB1 = HCLK/2 (max 50 MHz); its timers then run at HCLK
inline constexpr uint32_t pllcfgr_src_hse = 1u << 22;
inline constexpr uint32_t ahb1_gpioa = 1u << 0, ahb1_gpiob = 1u << 1;
inline constexpr uint32_t ahb2_otgfs = 1u << 7;
inline constexpr uint32_t apb1_tim2 = 1u << 0, apb1_usart2 = 1u << 17, apb1_pwr = 1u << 28;
inline constexpr uint32_t apb2_usart1 = 1u << 4, apb2_spi1 = 1u << 12;
inline constexpr uint32_t csr_iwdgrstf = 1u << 29, csr_rmvf = 1u << 24;
}  // namespace rcc

namespace flash {
inline volatile uint32_t& acr() { return reg(base::flash + 0x00); }
inline volatile uint32_t& keyr() { return reg(base::flash + 0x04); }
inline volatile uint32_t& sr() { return reg(base::flash + 0x0C); }
inline volatile uint32_t& cr() { return reg(base::flash + 0x10); }
inline constexpr uint32_t acr_latency_3ws = 3u, acr_prften = 1u << 8, acr_icen = 1u << 9, acr_dcen = 1u << 10;
inline constexpr uint32_t key1 = 0x45670123, key2 = 0xCDEF89AB;
inline constexpr uint32_t sr_bsy = 1u << 16, sr_error_mask = 0xF2u;  // OPERR, WRPERR, PGAERR, PGPERR, PGSERR
inline constexpr uint32_t cr_pg = 1u << 0, cr_ser = 1u << 1, cr_snb_shift = 3, cr_psize_x8 = 0u << 8,
                          cr_strt = 1u << 16, cr_lock = 1u << 31;
}  // namespace flash

namespace gpio {
struct Port {
  uint32_t address;
  volatile uint32_t& moder() const { return reg(address + 0x00); }
  volatile uint32_t& ospeedr() const { return reg(address + 0x08); }
  volatile uint32_t& pupdr() const { return reg(address + 0x0C); }
  volatile uint32_t& bsrr() const { return reg(address + 0x18); }
  volatile uint32_t& afrl() const { return reg(address + 0x20); }
  volatile uint32_t& afrh() const { return reg(address + 0x24); }
  // Mode 0 input, 1 output, 2 alternate function, 3 analog.
  void setMode(unsigned pin, uint32_t mode) const { moder() = (moder() & ~(3u << (2 * pin))) | (mode << (2 * pin)); }
  void setAlternate(unsigned pin, uint32_t function) const {
    volatile uint32_t& afr = pin < 8 ? afrl() : afrh();
    const unsigned shift = 4 * (pin % 8);
    afr = (afr & ~(0xFu << shift)) | (function << shift);
    setMode(pin, 2);
    ospeedr() = ospeedr() | (3u << (2 * pin));
  }
  void set(unsigned pin) const { bsrr() = 1u << pin; }
  void clear(unsigned pin) const { bsrr() = 1u << (pin + 16); }
};
inline constexpr Port a{base::gpioa};
inline constexpr Port b{base::gpiob};
}  // namespace gpio

namespace usart {
struct Port {
  uint32_t address;
  volatile uint32_t& sr() const { return reg(address + 0x00); }
  volatile uint32_t& dr() const { return reg(address + 0x04); }
  volatile uint32_t& brr() const { return reg(address + 0x08); }
  volatile uint32_t& cr1() const { return reg(address + 0x0C); }
};
inline constexpr Port usart1{base::usart1};
inline constexpr Port usart2{base::usart2};
inline constexpr uint32_t sr_ore = 1u << 3, sr_rxne = 1u << 5, sr_txe = 1u << 7;
inline constexpr uint32_t cr1_re = 1u << 2, cr1_te = 1u << 3, cr1_rxneie = 1u << 5, cr1_ue = 1u << 13;
inline constexpr unsigned irq_usart1 = 37;
}  // namespace usart

namespace spi {
inline volatile uint32_t& cr1() { return reg(base::spi1 + 0x00); }
inline volatile uint32_t& sr() { return reg(base::spi1 + 0x08); }
inline volatile uint32_t& dr() { return reg(base::spi1 + 0x0C); }
inline constexpr uint32_t cr1_mstr = 1u << 2, cr1_br_div16 = 3u << 3, cr1_spe = 1u << 6, cr1_ssi = 1u << 8,
                          cr1_ssm = 1u << 9;
inline constexpr uint32_t sr_rxne = 1u << 0, sr_txe = 1u << 1, sr_bsy = 1u << 7;
}  // namespace spi

namespace tim2 {
inline volatile uint32_t& cr1() { return reg(base::tim2 + 0x00); }
inline volatile uint32_t& egr() { return reg(base::tim2 + 0x14); }
inline volatile uint32_t& cnt() { return reg(base::tim2 + 0x24); }
inline volatile uint32_t& psc() { return reg(base::tim2 + 0x28); }
inline volatile uint32_t& arr() { return reg(base::tim2 + 0x2C); }
inline constexpr uint32_t cr1_cen = 1u << 0, egr_ug = 1u << 0;
}  // namespace tim2

namespace iwdg {
inline volatile uint32_t& kr() { return reg(base::iwdg + 0x00); }
inline volatile uint32_t& pr() { return reg(base::iwdg + 0x04); }
inline volatile uint32_t& rlr() { return reg(base::iwdg + 0x08); }
inline constexpr uint32_t key_start = 0xCCCC, key_reload = 0xAAAA, key_unlock = 0x5555;
}  // namespace iwdg

namespace systick {
inline volatile uint32_t& ctrl() { return reg(base::systick + 0x00); }
inline volatile uint32_t& load() { return reg(base::systick + 0x04); }
inline volatile uint32_t& val() { return reg(base::systick + 0x08); }
inline constexpr uint32_t ctrl_enable = 1u << 0, ctrl_tickint = 1u << 1, ctrl_cpu_clock = 1u << 2;
}  // namespace systick

namespace scb {
inline volatile uint32_t& vtor() { return reg(base::scb + 0x08); }
inline volatile uint32_t& aircr() { return reg(base::scb + 0x0C); }
inline volatile uint32_t& cpacr() { return reg(base::scb + 0x88); }
inline constexpr uint32_t aircr_sysreset = (0x05FAu << 16) | (1u << 2);
inline constexpr uint32_t cpacr_cp10_cp11_full = 0xFu << 20;
}  // namespace scb

inline void enableIrq(unsigned irq) { reg(base::nvic_iser + 4 * (irq / 32)) = 1u << (irq % 32); }

// Data-ready inputs (fw-drdy): SYSCFG routes a GPIO pin to its EXTI line, EXTI detects the edge
// (RM0383 §7.2, §10.3), the NVIC interrupt priority registers (one byte per IRQ, upper 4 bits used).
namespace syscfg {
inline constexpr uint32_t base = 0x40013800;
// EXTICR1..4 at 0x08..0x14: 4 bits per line (line n in EXTICR[n / 4], bits 4 * (n % 4)), 0 = port A, 1 = B.
inline volatile uint32_t& exticr(unsigned line) { return reg(base + 0x08 + 4 * (line / 4)); }
inline constexpr uint32_t port_a = 0, port_b = 1;
}  // namespace syscfg

namespace exti {
inline constexpr uint32_t base = 0x40013C00;
inline volatile uint32_t& imr() { return reg(base + 0x00); }
inline volatile uint32_t& rtsr() { return reg(base + 0x08); }
inline volatile uint32_t& ftsr() { return reg(base + 0x0C); }
inline volatile uint32_t& pr() { return reg(base + 0x14); }  // pending: write 1 to clear
inline constexpr unsigned irq_exti0 = 6, irq_exti1 = 7;  // lines 0 and 1 have their own vectors
}  // namespace exti

namespace rcc {
inline constexpr uint32_t apb2_syscfg = 1u << 14;
}  // namespace rcc

inline void setIrqPriority(unsigned irq, uint8_t priority) {
  *reinterpret_cast<volatile uint8_t*>(0xE000E400 + irq) = static_cast<uint8_t>(priority << 4);
}

}  // namespace rams::registers
