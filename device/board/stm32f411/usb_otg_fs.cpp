#include "usb_otg_fs.hpp"

#include "rams/registers/otg_fs.hpp"
#include "rams/registers/stm32f4.hpp"

namespace rams::board {
namespace {
using namespace registers;

constexpr uint32_t kRxFifoWords = 128, kEp0TxWords = 32, kEp1TxWords = 128, kEp2TxWords = 16, kEp3TxWords = 16;
static_assert(kRxFifoWords + kEp0TxWords + kEp1TxWords + kEp2TxWords + kEp3TxWords <= 320, "OTG_FS has 1.25 KB");
constexpr uint32_t kTurnaroundAhbAbove32MHz = 6;  // GUSBCFG.TRDT for HCLK >= 32 MHz (RM0383 table)
constexpr uint32_t kPolls = 100000;
constexpr uint32_t kNvicIcer = 0xE000E180;  // interrupt clear-enable registers

template <class Condition>
bool waitFor(Condition condition) {
  for (uint32_t i = 0; i < kPolls; ++i)
    if (condition()) return true;
  return false;
}

bool flushTransmitFifo(uint32_t fifo_number) {
  otg::grstctl() = otg::grstctl_txfflsh | (fifo_number << otg::grstctl_txfnum_shift);
  return waitFor([] { return (otg::grstctl() & otg::grstctl_txfflsh) == 0; });
}

void armSetup() {
  otg::doeptsiz(0) = otg::doeptsiz0_stupcnt_3 | otg::eptsiz_pktcnt_one | 3 * 8;
}
}  // namespace

bool UsbOtgFs::start(usb::UsbDevice& device, DelayMicroseconds delay) {
  device_ = &device;
  rcc::ahb2enr() = rcc::ahb2enr() | rcc::ahb2_otgfs;
  gpio::a.setAlternate(11, 10);  // OTG_FS_DM
  gpio::a.setAlternate(12, 10);  // OTG_FS_DP

  if (!waitFor([] { return (otg::grstctl() & otg::grstctl_ahbidl) != 0; })) return false;
  otg::grstctl() = otg::grstctl_csrst;
  if (!waitFor([] { return (otg::grstctl() & otg::grstctl_csrst) == 0; })) return false;
  delay(10);
  otg::gusbcfg() = otg::gusbcfg_physel | otg::gusbcfg_fdmod | (kTurnaroundAhbAbove32MHz << otg::gusbcfg_trdt_shift);
  delay(25000);  // forcing device mode takes effect after 25 ms
  otg::gccfg() = otg::gccfg_pwrdwn | otg::gccfg_novbussens;  // transceiver on, VBUS not sensed
  otg::pcgcctl() = 0;
  otg::dctl() = otg::dctl_sdis;  // disconnected until set up
  otg::dcfg() = otg::dcfg_dspd_full_speed;

  otg::grxfsiz() = kRxFifoWords;
  uint32_t start_word = kRxFifoWords;
  otg::dieptxf0() = kEp0TxWords << 16 | start_word;
  start_word += kEp0TxWords;
  otg::dieptxf(1) = kEp1TxWords << 16 | start_word;
  start_word += kEp1TxWords;
  otg::dieptxf(2) = kEp2TxWords << 16 | start_word;
  start_word += kEp2TxWords;
  otg::dieptxf(3) = kEp3TxWords << 16 | start_word;
  flushTransmitFifo(0x10);
  otg::grstctl() = otg::grstctl_rxfflsh;
  waitFor([] { return (otg::grstctl() & otg::grstctl_rxfflsh) == 0; });

  otg::diepmsk() = 0;
  otg::doepmsk() = 0;
  otg::daintmsk() = 0;
  for (unsigned endpoint = 0; endpoint < kEndpoints; ++endpoint) {
    otg::diepint(endpoint) = 0xFF;
    otg::doepint(endpoint) = 0xFF;
  }
  otg::gintsts() = 0xFFFFFFFFu;
  otg::gintmsk() = otg::gint_rxflvl | otg::gint_usbrst | otg::gint_enumdne | otg::gint_iepint | otg::gint_oepint |
                   otg::gint_usbsusp | otg::gint_wkupint;
  otg::gahbcfg() = otg::gahbcfg_gintmsk;
  // Below the data-ready lines (priority 0): their edge timestamps never wait for a USB handler.
  setIrqPriority(otg::irq, 1);
  enableIrq(otg::irq);
  otg::dctl() = otg::dctl() & ~otg::dctl_sdis;  // D+ pull-up: connect
  return true;
}

UsbOtgFs::InterruptMask::InterruptMask() {
  reg(kNvicIcer + 4 * (otg::irq / 32)) = 1u << (otg::irq % 32);
  asm volatile("dsb\n isb" ::: "memory");
}

UsbOtgFs::InterruptMask::~InterruptMask() { enableIrq(otg::irq); }

void UsbOtgFs::onInterrupt() {
  const uint32_t status = otg::gintsts() & otg::gintmsk();
  if (status & otg::gint_usbrst) {
    otg::gintsts() = otg::gint_usbrst;
    onBusReset();
  }
  if (status & otg::gint_enumdne) {
    otg::gintsts() = otg::gint_enumdne;
    otg::diepctl(0) = otg::diepctl(0) & ~otg::epctl_mpsiz_mask;  // MPSIZ 0 = 64 bytes on EP0
    otg::dctl() = otg::dctl() | otg::dctl_cginak;
  }
  if (status & otg::gint_rxflvl) readReceiveFifo();
  if (status & otg::gint_oepint) serviceOutEndpoints();
  if (status & otg::gint_iepint) serviceInEndpoints();
  if (status & (otg::gint_usbsusp | otg::gint_wkupint)) otg::gintsts() = otg::gint_usbsusp | otg::gint_wkupint;
}

void UsbOtgFs::onBusReset() {
  flushTransmitFifo(0x10);
  for (unsigned endpoint = 0; endpoint < kEndpoints; ++endpoint) {
    otg::diepint(endpoint) = 0xFF;
    otg::doepint(endpoint) = 0xFF;
    otg::doepctl(endpoint) = otg::doepctl(endpoint) | otg::epctl_snak;
    out_ready_[endpoint] = false;
  }
  otg::daintmsk() = 1u << 0 | 1u << 16;  // EP0 IN and OUT
  otg::doepmsk() = otg::epint_stup | otg::epint_xfrc;
  otg::diepmsk() = otg::epint_xfrc;
  otg::dcfg() = otg::dcfg() & ~otg::dcfg_dad_mask;
  armSetup();
  if (device_) device_->onBusReset();
}

void UsbOtgFs::readReceiveFifo() {
  // Bounded: the RX FIFO holds at most kRxFifoWords entries' worth of packets.
  otg::gintmsk() = otg::gintmsk() & ~otg::gint_rxflvl;
  for (uint32_t entries = 0; entries < kRxFifoWords && (otg::gintsts() & otg::gint_rxflvl); ++entries) {
    const uint32_t status = otg::grxstsp();
    const unsigned endpoint = status & otg::grxsts_epnum_mask;
    const uint32_t size = (status & otg::grxsts_bcnt_mask) >> otg::grxsts_bcnt_shift;
    const uint32_t kind = (status & otg::grxsts_pktsts_mask) >> otg::grxsts_pktsts_shift;
    uint8_t* target = nullptr;
    size_t capacity = 0;
    if (kind == otg::pktsts_setup_data) {
      target = setup_;
      capacity = sizeof setup_;
    } else if (kind == otg::pktsts_out_data && endpoint < kEndpoints) {
      target = out_data_[endpoint];
      capacity = kPacket;
      out_size_[endpoint] = size < kPacket ? size : kPacket;
      out_ready_[endpoint] = true;
    }
    // Every word of the packet is popped, whatever fits in the target.
    for (uint32_t offset = 0; offset < size; offset += 4) {
      const uint32_t word = otg::fifo(0);
      for (uint32_t byte = 0; byte < 4 && offset + byte < capacity; ++byte)
        if (target && offset + byte < size) target[offset + byte] = static_cast<uint8_t>(word >> (8 * byte));
    }
  }
  otg::gintmsk() = otg::gintmsk() | otg::gint_rxflvl;
}

void UsbOtgFs::serviceOutEndpoints() {
  const uint32_t pending = (otg::daint() & otg::daintmsk()) >> 16;
  for (unsigned endpoint = 0; endpoint < kEndpoints; ++endpoint) {
    if ((pending & (1u << endpoint)) == 0) continue;
    const uint32_t flags = otg::doepint(endpoint) & otg::doepmsk();
    otg::doepint(endpoint) = flags;
    if ((flags & otg::epint_xfrc) && out_ready_[endpoint]) {
      out_ready_[endpoint] = false;
      device_->onOutData(static_cast<uint8_t>(endpoint), out_data_[endpoint], out_size_[endpoint]);
    }
    if (endpoint == 0 && (flags & otg::epint_stup)) {
      // A SETUP ends any control transfer: a reply packet the host never took must not go out first.
      if (otg::diepctl(0) & otg::epctl_epena) {
        otg::diepctl(0) = otg::diepctl(0) | otg::epctl_snak | otg::epctl_epdis;
        waitFor([] { return (otg::diepint(0) & otg::epint_epdisd) != 0; });
        otg::diepint(0) = otg::epint_epdisd;
        flushTransmitFifo(0);
      }
      armSetup();
      device_->onSetup(setup_);
    }
  }
}

void UsbOtgFs::serviceInEndpoints() {
  const uint32_t pending = otg::daint() & otg::daintmsk() & 0xFFFFu;
  for (unsigned endpoint = 0; endpoint < kEndpoints; ++endpoint) {
    if ((pending & (1u << endpoint)) == 0) continue;
    const uint32_t flags = otg::diepint(endpoint) & otg::diepmsk();
    otg::diepint(endpoint) = flags;
    if (flags & otg::epint_xfrc) device_->onInComplete(static_cast<uint8_t>(endpoint));
  }
}

void UsbOtgFs::setAddress(uint8_t address) {
  otg::dcfg() = (otg::dcfg() & ~otg::dcfg_dad_mask) | (static_cast<uint32_t>(address) << otg::dcfg_dad_shift);
}

void UsbOtgFs::configureEndpoint(uint8_t address, usb::EndpointType type, uint16_t max_packet_size) {
  const unsigned endpoint = usb::endpointNumber(address);
  if (endpoint == 0 || endpoint >= kEndpoints) return;
  const uint32_t control = (max_packet_size & otg::epctl_mpsiz_mask) |
                           static_cast<uint32_t>(type) << otg::epctl_eptyp_shift | otg::epctl_sd0pid |
                           otg::epctl_usbaep | otg::epctl_snak;
  if (usb::isIn(address)) {
    otg::diepctl(endpoint) = control | endpoint << otg::epctl_txfnum_shift;  // TX FIFO n for IN endpoint n
    otg::daintmsk() = otg::daintmsk() | 1u << endpoint;
  } else {
    otg::doepctl(endpoint) = control;
    otg::daintmsk() = otg::daintmsk() | 1u << (16 + endpoint);
  }
}

void UsbOtgFs::deconfigureEndpoint(uint8_t address) {
  const unsigned endpoint = usb::endpointNumber(address);
  if (endpoint == 0 || endpoint >= kEndpoints) return;
  if (usb::isIn(address)) {
    if (otg::diepctl(endpoint) & otg::epctl_epena) {
      otg::diepctl(endpoint) = otg::diepctl(endpoint) | otg::epctl_snak | otg::epctl_epdis;
      waitFor([endpoint] { return (otg::diepint(endpoint) & otg::epint_epdisd) != 0; });
      otg::diepint(endpoint) = otg::epint_epdisd;
    }
    otg::diepctl(endpoint) = 0;
    flushTransmitFifo(endpoint);
    otg::daintmsk() = otg::daintmsk() & ~(1u << endpoint);
  } else {
    if (otg::doepctl(endpoint) & otg::epctl_epena) otg::doepctl(endpoint) = otg::epctl_snak | otg::epctl_epdis;
    otg::doepctl(endpoint) = 0;
    out_ready_[endpoint] = false;
    otg::daintmsk() = otg::daintmsk() & ~(1u << (16 + endpoint));
  }
}

void UsbOtgFs::setStall(uint8_t address, bool stalled) {
  const unsigned endpoint = usb::endpointNumber(address);
  if (endpoint >= kEndpoints) return;
  volatile uint32_t& control = usb::isIn(address) ? otg::diepctl(endpoint) : otg::doepctl(endpoint);
  if (stalled) {
    uint32_t value = control | otg::epctl_stall;
    if (usb::isIn(address) && (value & otg::epctl_epena)) value |= otg::epctl_epdis;  // drop the queued packet
    control = value;
    if (usb::isIn(address)) flushTransmitFifo(endpoint);
  } else {
    control = (control & ~otg::epctl_stall) | (endpoint != 0 ? otg::epctl_sd0pid : 0u);
  }
}

void UsbOtgFs::transmit(uint8_t address, const uint8_t* data, size_t size) {
  const unsigned endpoint = usb::endpointNumber(address);
  if (endpoint >= kEndpoints || size > kPacket) return;
  otg::dieptsiz(endpoint) = otg::eptsiz_pktcnt_one | static_cast<uint32_t>(size);
  otg::diepctl(endpoint) = otg::diepctl(endpoint) | otg::epctl_cnak | otg::epctl_epena;
  const uint32_t words = static_cast<uint32_t>((size + 3) / 4);
  // One packet at a time per endpoint and every TX FIFO holds >= 16 words, so the space is there.
  waitFor([endpoint, words] { return (otg::dtxfsts(endpoint) & 0xFFFFu) >= words; });
  for (uint32_t word_index = 0; word_index < words; ++word_index) {
    uint32_t word = 0;
    for (uint32_t byte = 0; byte < 4; ++byte) {
      const size_t at = 4 * word_index + byte;
      if (at < size) word |= static_cast<uint32_t>(data[at]) << (8 * byte);
    }
    otg::fifo(endpoint) = word;
  }
}

void UsbOtgFs::armReceive(uint8_t address) {
  const unsigned endpoint = usb::endpointNumber(address);
  if (endpoint >= kEndpoints) return;
  otg::doeptsiz(endpoint) =
      (endpoint == 0 ? otg::doeptsiz0_stupcnt_3 : 0u) | otg::eptsiz_pktcnt_one | static_cast<uint32_t>(kPacket);
  otg::doepctl(endpoint) = otg::doepctl(endpoint) | otg::epctl_cnak | otg::epctl_epena;
}

}  // namespace rams::board
