// STM32F4 USB OTG_FS core (Synopsys DWC2, device mode) register definitions written for RAMS from
// RM0383 (STM32F411) chapter 22: only what the device-mode driver uses.
#pragma once
#include <cstdint>

#include "rams/registers/stm32f4.hpp"

namespace rams::registers::otg {
inline volatile uint32_t& at(uint32_t offset) { return reg(base::otg_fs + offset); }

// Core global registers.
inline volatile uint32_t& gahbcfg() { return at(0x008); }
inline volatile uint32_t& gusbcfg() { return at(0x00C); }
inline volatile uint32_t& grstctl() { return at(0x010); }
inline volatile uint32_t& gintsts() { return at(0x014); }
inline volatile uint32_t& gintmsk() { return at(0x018); }
inline volatile uint32_t& grxstsp() { return at(0x020); }
inline volatile uint32_t& grxfsiz() { return at(0x024); }
inline volatile uint32_t& dieptxf0() { return at(0x028); }  // EP0 TX FIFO: start (15:0), depth (31:16), words
inline volatile uint32_t& gccfg() { return at(0x038); }
inline volatile uint32_t& dieptxf(unsigned endpoint) { return at(0x104 + 4 * (endpoint - 1)); }  // 1..3

inline constexpr uint32_t gahbcfg_gintmsk = 1u << 0;
inline constexpr uint32_t gusbcfg_physel = 1u << 6, gusbcfg_trdt_shift = 10, gusbcfg_trdt_mask = 0xFu << 10,
                          gusbcfg_fdmod = 1u << 30;
inline constexpr uint32_t grstctl_csrst = 1u << 0, grstctl_rxfflsh = 1u << 4, grstctl_txfflsh = 1u << 5,
                          grstctl_txfnum_shift = 6, grstctl_txfnum_all = 0x10u << 6, grstctl_ahbidl = 1u << 31;
inline constexpr uint32_t gint_rxflvl = 1u << 4, gint_usbsusp = 1u << 11, gint_usbrst = 1u << 12,
                          gint_enumdne = 1u << 13, gint_iepint = 1u << 18, gint_oepint = 1u << 19,
                          gint_wkupint = 1u << 31;
// GRXSTSP (device): endpoint 3:0, byte count 14:4, packet status 20:17.
inline constexpr uint32_t grxsts_epnum_mask = 0xFu, grxsts_bcnt_shift = 4, grxsts_bcnt_mask = 0x7FFu << 4,
                          grxsts_pktsts_shift = 17, grxsts_pktsts_mask = 0xFu << 17;
inline constexpr uint32_t pktsts_out_data = 2, pktsts_out_complete = 3, pktsts_setup_complete = 4,
                          pktsts_setup_data = 6;
// GCCFG on the F401/F411 core: transceiver power, VBUS sensing.
inline constexpr uint32_t gccfg_pwrdwn = 1u << 16, gccfg_vbusbsen = 1u << 19, gccfg_novbussens = 1u << 21;

// Device-mode registers.
inline volatile uint32_t& dcfg() { return at(0x800); }
inline volatile uint32_t& dctl() { return at(0x804); }
inline volatile uint32_t& diepmsk() { return at(0x810); }
inline volatile uint32_t& doepmsk() { return at(0x814); }
inline volatile uint32_t& daint() { return at(0x818); }
inline volatile uint32_t& daintmsk() { return at(0x81C); }
inline volatile uint32_t& diepctl(unsigned endpoint) { return at(0x900 + 0x20 * endpoint); }
inline volatile uint32_t& diepint(unsigned endpoint) { return at(0x908 + 0x20 * endpoint); }
inline volatile uint32_t& dieptsiz(unsigned endpoint) { return at(0x910 + 0x20 * endpoint); }
inline volatile uint32_t& dtxfsts(unsigned endpoint) { return at(0x918 + 0x20 * endpoint); }
inline volatile uint32_t& doepctl(unsigned endpoint) { return at(0xB00 + 0x20 * endpoint); }
inline volatile uint32_t& doepint(unsigned endpoint) { return at(0xB08 + 0x20 * endpoint); }
inline volatile uint32_t& doeptsiz(unsigned endpoint) { return at(0xB10 + 0x20 * endpoint); }
inline volatile uint32_t& pcgcctl() { return at(0xE00); }
inline volatile uint32_t& fifo(unsigned endpoint) { return at(0x1000 + 0x1000 * endpoint); }

inline constexpr uint32_t dcfg_dspd_full_speed = 3u, dcfg_dad_shift = 4, dcfg_dad_mask = 0x7Fu << 4;
inline constexpr uint32_t dctl_sdis = 1u << 1, dctl_cginak = 1u << 8;
// DIEPCTLx / DOEPCTLx.
inline constexpr uint32_t epctl_mpsiz_mask = 0x7FFu, epctl_usbaep = 1u << 15, epctl_eptyp_shift = 18,
                          epctl_stall = 1u << 21, epctl_txfnum_shift = 22, epctl_cnak = 1u << 26,
                          epctl_snak = 1u << 27, epctl_sd0pid = 1u << 28, epctl_epdis = 1u << 30,
                          epctl_epena = 1u << 31;
// DIEPINTx / DOEPINTx.
inline constexpr uint32_t epint_xfrc = 1u << 0, epint_epdisd = 1u << 1, epint_stup = 1u << 3;
// DIEPTSIZx / DOEPTSIZx: transfer size (18:0, EP0 6:0), packet count (28:19, EP0 OUT bit 19),
// EP0 OUT SETUP packet count (30:29).
inline constexpr uint32_t eptsiz_pktcnt_one = 1u << 19, doeptsiz0_stupcnt_3 = 3u << 29;

inline constexpr unsigned irq = 67;
}  // namespace rams::registers::otg
