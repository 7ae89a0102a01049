// The USB control pipe and descriptors against a fake endpoint layer: a Linux enumeration replayed
// step by step (USB 2.0 ch. 9, CDC 1.2), every reply parsed back and checked byte for byte, the
// standard and CDC requests, and hostile SETUP packets (wrong direction, absurd wLength, bad indices).
// Over 400 lines: one enumeration, step by step; split, the steps would lose their order.
#include <gtest/gtest.h>

#include <random>
#include <string>

#include "fake_usb_host.hpp"
#include "rams/usb/cdc_acm.hpp"

namespace rams::test {
namespace {
using usb::Descriptors;
namespace type = usb::descriptor_type;
namespace req = usb::request;

constexpr uint8_t kIn = 0x80, kOut = 0x00;
constexpr uint8_t kStandardDevice = 0x00, kStandardInterface = 0x01, kStandardEndpoint = 0x02;
constexpr uint8_t kClassInterface = 0x21;

uint16_t word(const Bytes& bytes, size_t offset) {
  return static_cast<uint16_t>(bytes.at(offset) | bytes.at(offset + 1) << 8);
}

std::string utf16Text(const Bytes& descriptor) {
  std::string text;
  EXPECT_GE(descriptor.size(), 2u);
  EXPECT_EQ(descriptor.at(0), descriptor.size());
  EXPECT_EQ(descriptor.at(1), type::string);
  for (size_t i = 2; i + 1 < descriptor.size(); i += 2) {
    EXPECT_EQ(descriptor[i + 1], 0) << "non-ASCII code unit";
    text.push_back(static_cast<char>(descriptor[i]));
  }
  return text;
}

Bytes getDescriptor(uint8_t descriptor, uint8_t index, uint16_t length, uint16_t language = 0) {
  return setupPacket(kIn | kStandardDevice, req::get_descriptor, static_cast<uint16_t>(descriptor << 8 | index),
                     language, length);
}

// One device with its fake controller and a host.
struct Rig {
  explicit Rig(const char* serial = "RAMS-0001", bool address_before_status = false)
      : identity(withSerial(serial)) {
    endpoints.address_before_status = address_before_status;
  }
  static usb::UsbIdentity withSerial(const char* serial) {
    usb::UsbIdentity result;
    result.serial_number = serial;
    return result;
  }
  const usb::UsbIdentity identity;
  FakeEndpoints endpoints;
  usb::CdcAcm cdc{endpoints, identity};
  UsbHost host{endpoints, cdc.device()};

  // Up to SET_CONFIGURATION 1.
  void configure() {
    host.busReset();
    ASSERT_FALSE(host.control(setupPacket(kOut, req::set_address, 7, 0, 0)).stalled);
    ASSERT_FALSE(host.control(setupPacket(kOut, req::set_configuration, 1, 0, 0)).stalled);
  }
};

struct ParsedConfiguration {
  int interfaces = 0, associations = 0, endpoints_declared = 0;
  std::vector<Bytes> endpoints, functional;
};

// Walks a configuration descriptor by bLength; every descriptor must fit inside wTotalLength.
ParsedConfiguration parseConfiguration(const Bytes& bytes) {
  ParsedConfiguration parsed;
  EXPECT_EQ(word(bytes, 2), bytes.size()) << "wTotalLength";
  size_t offset = 0;
  while (offset < bytes.size()) {
    const uint8_t length = bytes[offset];
    EXPECT_GE(length, 2) << "at " << offset;
    EXPECT_LE(offset + length, bytes.size()) << "descriptor past wTotalLength at " << offset;
    if (length < 2 || offset + length > bytes.size()) break;
    const Bytes one(bytes.begin() + static_cast<long>(offset), bytes.begin() + static_cast<long>(offset + length));
    switch (one[1]) {
      case type::configuration:
        EXPECT_EQ(offset, 0u);
        EXPECT_EQ(length, 9);
        break;
      case type::interface_association:
        EXPECT_EQ(length, 8);
        ++parsed.associations;
        break;
      case type::interface:
        EXPECT_EQ(length, 9);
        ++parsed.interfaces;
        parsed.endpoints_declared += one[4];
        break;
      case type::endpoint:
        EXPECT_EQ(length, 7);
        parsed.endpoints.push_back(one);
        break;
      case type::cs_interface:
        parsed.functional.push_back(one);
        break;
      default:
        ADD_FAILURE() << "unexpected descriptor type " << int(one[1]);
    }
    offset += length;
  }
  EXPECT_EQ(offset, bytes.size());
  return parsed;
}

void checkDeviceDescriptor(const Bytes& device) {
  ASSERT_EQ(device.size(), 18u);
  EXPECT_EQ(device[0], 18);
  EXPECT_EQ(device[1], type::device);
  EXPECT_EQ(word(device, 2), 0x0200);                       // bcdUSB 2.0
  EXPECT_EQ(Bytes(device.begin() + 4, device.begin() + 7), (Bytes{0xEF, 0x02, 0x01}));  // IAD class triple
  EXPECT_EQ(device[7], 64);                                 // bMaxPacketSize0
  EXPECT_EQ(word(device, 8), 0x0483);
  EXPECT_EQ(word(device, 10), 0x5740);
  EXPECT_EQ(word(device, 12), 0x0010);                      // bcdDevice of firmware 0.1.0
  EXPECT_EQ(Bytes(device.begin() + 14, device.end()), (Bytes{1, 2, 3, 1}));  // strings, one configuration
}

void checkConfiguration(const Bytes& configuration) {
  ASSERT_EQ(configuration.size(), 75u);
  EXPECT_EQ(configuration[4], 2);     // bNumInterfaces
  EXPECT_EQ(configuration[5], 1);     // bConfigurationValue
  EXPECT_EQ(configuration[7] & 0x80, 0x80);  // reserved bit 7 set
  const ParsedConfiguration parsed = parseConfiguration(configuration);
  EXPECT_EQ(parsed.associations, 1);
  EXPECT_EQ(parsed.interfaces, 2);
  EXPECT_EQ(parsed.endpoints_declared, 3);
  // IAD right after the configuration: interfaces 0..1, CDC / ACM.
  EXPECT_EQ(Bytes(configuration.begin() + 9, configuration.begin() + 17), (Bytes{8, 11, 0, 2, 2, 2, 0, 0}));
  // Interface 0: CDC communication / ACM; interface 1: CDC data.
  EXPECT_EQ(Bytes(configuration.begin() + 17, configuration.begin() + 26), (Bytes{9, 4, 0, 0, 1, 2, 2, 0, 0}));
  ASSERT_EQ(parsed.functional.size(), 4u);
  EXPECT_EQ(parsed.functional[0], (Bytes{5, 0x24, 0x00, 0x20, 0x01}));  // header, CDC 1.20
  EXPECT_EQ(parsed.functional[1], (Bytes{5, 0x24, 0x01, 0x00, 0x01}));  // call management -> data interface 1
  EXPECT_EQ(parsed.functional[2], (Bytes{4, 0x24, 0x02, 0x06}));        // ACM: line coding, break
  EXPECT_EQ(parsed.functional[3], (Bytes{5, 0x24, 0x06, 0x00, 0x01}));  // union 0 -> 1
  ASSERT_EQ(parsed.endpoints.size(), 3u);
  EXPECT_EQ(parsed.endpoints[0], (Bytes{7, 5, 0x82, 0x03, 16, 0, 16}));  // notification, interrupt IN
  EXPECT_EQ(parsed.endpoints[1], (Bytes{7, 5, 0x01, 0x02, 64, 0, 0}));   // bulk OUT
  EXPECT_EQ(parsed.endpoints[2], (Bytes{7, 5, 0x81, 0x02, 64, 0, 0}));   // bulk IN
  EXPECT_EQ(Bytes(configuration.begin() + 52, configuration.begin() + 61), (Bytes{9, 4, 1, 0, 2, 0x0A, 0, 0, 0}));
}

// The sequence a Linux host (hub driver, usb core, cdc-acm) sends to a new full-speed device.
TEST(UsbControl, LinuxEnumerationSequence) {
  Rig rig;
  UsbHost& host = rig.host;
  host.busReset();
  // "New scheme": 64-byte GET_DESCRIPTOR at address 0 to learn bMaxPacketSize0, then another reset.
  ControlResult first = host.control(getDescriptor(type::device, 0, 64));
  ASSERT_FALSE(first.stalled);
  EXPECT_EQ(first.packets, 1);
  EXPECT_FALSE(first.zero_length);  // 18 < 64: the short packet ends the stage
  checkDeviceDescriptor(first.data);
  host.busReset();

  ASSERT_FALSE(host.control(setupPacket(kOut, req::set_address, 5, 0, 0)).stalled);
  // Applied after the status stage (the reset before it wrote 0).
  EXPECT_EQ(rig.endpoints.address_calls, (std::vector<uint8_t>{0, 0, 5}));
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::addressed);

  const ControlResult device = host.control(getDescriptor(type::device, 0, 18));
  EXPECT_EQ(device.data, first.data);
  const ControlResult head = host.control(getDescriptor(type::configuration, 0, 9));
  ASSERT_EQ(head.data.size(), 9u);
  const uint16_t total = word(head.data, 2);
  const ControlResult configuration = host.control(getDescriptor(type::configuration, 0, total));
  EXPECT_EQ(configuration.packets, 2);  // 64 + 11
  EXPECT_FALSE(configuration.zero_length);
  checkConfiguration(configuration.data);
  EXPECT_EQ(Bytes(configuration.data.begin(), configuration.data.begin() + 9), head.data);

  const ControlResult languages = host.control(getDescriptor(type::string, 0, 255));
  EXPECT_EQ(languages.data, (Bytes{4, 3, 0x09, 0x04}));
  EXPECT_EQ(utf16Text(host.control(getDescriptor(type::string, 2, 255, 0x0409)).data), "RAMS rotation angle sensor");
  // deploy/udev/99-rams.rules matches the manufacturer "RAMS" exactly.
  EXPECT_EQ(utf16Text(host.control(getDescriptor(type::string, 1, 255, 0x0409)).data), "RAMS");
  EXPECT_EQ(utf16Text(host.control(getDescriptor(type::string, 3, 255, 0x0409)).data), "RAMS-0001");

  ASSERT_FALSE(host.control(setupPacket(kOut, req::set_configuration, 1, 0, 0)).stalled);
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::configured);
  ASSERT_EQ(rig.endpoints.configured.size(), 3u);
  EXPECT_EQ(rig.endpoints.configured.at(0x82).type, usb::EndpointType::interrupt);
  EXPECT_EQ(rig.endpoints.configured.at(0x82).max_packet_size, 16);
  EXPECT_EQ(rig.endpoints.configured.at(0x01).type, usb::EndpointType::bulk);
  EXPECT_EQ(rig.endpoints.configured.at(0x81).max_packet_size, 64);
  EXPECT_TRUE(rig.endpoints.armed.count(0x01)) << "bulk OUT ready for the host";

  // cdc-acm: line coding 115200 8N1, then DTR|RTS when a program opens the tty.
  const Bytes coding{0x00, 0xC2, 0x01, 0x00, 0, 0, 8};
  ASSERT_FALSE(host.control(setupPacket(kClassInterface, 0x20, 0, 0, 7), coding).stalled);
  EXPECT_EQ(rig.cdc.lineCoding().baud, 115200u);
  EXPECT_FALSE(rig.cdc.hostOpen());
  ASSERT_FALSE(host.control(setupPacket(kClassInterface, 0x22, 3, 0, 0)).stalled);
  EXPECT_TRUE(rig.cdc.hostOpen());
  EXPECT_TRUE(rig.cdc.takeHostOpened());
  EXPECT_FALSE(rig.cdc.takeHostOpened()) << "reported once per open";
  const ControlResult read_back = host.control(setupPacket(kIn | kClassInterface, 0x21, 0, 0, 7));
  EXPECT_EQ(read_back.data, coding);
  EXPECT_EQ(rig.cdc.device().stalledRequests(), 0u);
}

TEST(UsbControl, AddressAppliedOnlyAfterTheStatusStage) {
  Rig rig;
  rig.host.busReset();
  const Bytes set_address = setupPacket(kOut, req::set_address, 9, 0, 0);
  rig.cdc.device().onSetup(set_address.data());
  EXPECT_EQ(rig.endpoints.address_calls, (std::vector<uint8_t>{0})) << "the status stage still goes to address 0";
  ASSERT_TRUE(rig.endpoints.pending.count(0x80));
  rig.endpoints.pending.erase(0x80);
  rig.cdc.device().onInComplete(0);
  EXPECT_EQ(rig.endpoints.address_calls, (std::vector<uint8_t>{0, 9}));
}

TEST(UsbControl, AddressBeforeStatusForControllersThatLatchIt) {
  Rig rig("RAMS-0001", true);
  rig.host.busReset();
  const Bytes set_address = setupPacket(kOut, req::set_address, 9, 0, 0);
  rig.cdc.device().onSetup(set_address.data());
  EXPECT_EQ(rig.endpoints.address_calls, (std::vector<uint8_t>{0, 9})) << "set before the status stage";
  EXPECT_TRUE(rig.endpoints.pending.count(0x80));
}

TEST(UsbControl, ZeroLengthPacketOnlyWhenTheReplyEndsOnAPacketBoundaryShortOfWLength) {
  // A 31-character serial number: a 64-byte string descriptor, exactly one packet.
  Rig rig("RAMS-0123456789ABCDEFGHIJKLMNOP");
  rig.host.busReset();
  ControlResult longer = rig.host.control(getDescriptor(type::string, 3, 255, 0x0409));
  EXPECT_EQ(longer.data.size(), 64u);
  EXPECT_EQ(longer.packets, 2);
  EXPECT_TRUE(longer.zero_length);
  ControlResult exact = rig.host.control(getDescriptor(type::string, 3, 64, 0x0409));
  EXPECT_EQ(exact.data, longer.data);
  EXPECT_EQ(exact.packets, 1) << "wLength reached: no ZLP";
  // Shorter wLength than the descriptor: cut, no ZLP even at a packet boundary.
  ControlResult shorter = rig.host.control(getDescriptor(type::configuration, 0, 64));
  EXPECT_EQ(shorter.data.size(), 64u);
  EXPECT_EQ(shorter.packets, 1);
  ControlResult cut = rig.host.control(getDescriptor(type::device, 0, 8));
  EXPECT_EQ(cut.data.size(), 8u);
  // wLength far beyond: the whole descriptor, ended by its short last packet.
  ControlResult whole = rig.host.control(getDescriptor(type::configuration, 0, 0xFFFF));
  EXPECT_EQ(whole.data.size(), 75u);
  EXPECT_FALSE(whole.zero_length);
  EXPECT_EQ(utf16Text(longer.data), "RAMS-0123456789ABCDEFGHIJKLMNOP");
}

TEST(UsbControl, SerialNumberLongerThanTheBufferIsCut) {
  const std::string serial = "RAMS-0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ";
  Rig rig(serial.c_str());
  rig.host.busReset();
  const std::string text = utf16Text(rig.host.control(getDescriptor(type::string, 3, 255, 0x0409)).data);
  EXPECT_EQ(text, serial.substr(0, Descriptors::kMaxStringCharacters));
}

TEST(UsbControl, BcdDeviceFromTheFirmwareVersion) {
  EXPECT_EQ(usb::bcdFromVersion("0.1.0"), 0x0010);
  EXPECT_EQ(usb::bcdFromVersion("12.3.4"), 0x1234);
  EXPECT_EQ(usb::bcdFromVersion("1.10.0"), 0x0190);  // minor clamped to one digit
  EXPECT_EQ(usb::bcdFromVersion("100.0.1"), 0x9901);
  EXPECT_EQ(usb::bcdFromVersion(""), 0x0000);
  EXPECT_EQ(usb::bcdFromVersion("x"), 0x0000);
  EXPECT_EQ(usb::bcdFromVersion(nullptr), 0x0000);
}

TEST(UsbControl, StandardRequestsWhenConfigured) {
  Rig rig;
  rig.configure();
  UsbHost& host = rig.host;
  EXPECT_EQ(host.control(setupPacket(kIn, req::get_configuration, 0, 0, 1)).data, (Bytes{1}));
  EXPECT_EQ(host.control(setupPacket(kIn, req::get_status, 0, 0, 2)).data, (Bytes{0, 0}));
  EXPECT_EQ(host.control(setupPacket(kIn | kStandardInterface, req::get_status, 0, 1, 2)).data, (Bytes{0, 0}));
  EXPECT_EQ(host.control(setupPacket(kIn | kStandardInterface, req::get_interface, 0, 0, 1)).data, (Bytes{0}));
  EXPECT_FALSE(host.control(setupPacket(kStandardInterface, req::set_interface, 0, 1, 0)).stalled);
  EXPECT_TRUE(host.control(setupPacket(kStandardInterface, req::set_interface, 1, 1, 0)).stalled) << "no alt 1";

  // Endpoint halt: set, read back, cleared by CLEAR_FEATURE (Linux does this after a stalled bulk transfer).
  const Bytes endpoint_status = setupPacket(kIn | kStandardEndpoint, req::get_status, 0, 0x81, 2);
  EXPECT_EQ(host.control(endpoint_status).data, (Bytes{0, 0}));
  EXPECT_FALSE(host.control(setupPacket(kStandardEndpoint, req::set_feature, 0, 0x81, 0)).stalled);
  EXPECT_TRUE(rig.endpoints.stalled.count(0x81));
  EXPECT_EQ(host.control(endpoint_status).data, (Bytes{1, 0}));
  EXPECT_FALSE(host.control(setupPacket(kStandardEndpoint, req::clear_feature, 0, 0x81, 0)).stalled);
  EXPECT_FALSE(rig.endpoints.stalled.count(0x81));
  EXPECT_EQ(host.control(endpoint_status).data, (Bytes{0, 0}));
  EXPECT_EQ(host.control(setupPacket(kIn | kStandardEndpoint, req::get_status, 0, 0x80, 2)).data, (Bytes{0, 0}));

  // SET_CONFIGURATION 0 closes the function; back to addressed.
  EXPECT_FALSE(host.control(setupPacket(kOut, req::set_configuration, 0, 0, 0)).stalled);
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::addressed);
  EXPECT_TRUE(rig.endpoints.configured.empty());
  EXPECT_EQ(host.control(setupPacket(kIn, req::get_configuration, 0, 0, 1)).data, (Bytes{0}));
  EXPECT_EQ(rig.cdc.device().stalledRequests(), 1u);  // the alternate setting 1
}

TEST(UsbControl, BusResetReturnsToTheDefaultState) {
  Rig rig;
  rig.configure();
  ASSERT_FALSE(rig.host.control(setupPacket(kClassInterface, 0x22, 1, 0, 0)).stalled);
  ASSERT_TRUE(rig.cdc.hostOpen());
  rig.host.busReset();
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::default_);
  EXPECT_EQ(rig.cdc.device().address(), 0);
  EXPECT_EQ(rig.cdc.device().configuration(), 0);
  EXPECT_FALSE(rig.cdc.hostOpen());
  EXPECT_TRUE(rig.host.control(setupPacket(kOut, req::set_configuration, 1, 0, 0)).stalled)
      << "no configuration in the default state";
  EXPECT_TRUE(rig.host.control(setupPacket(kClassInterface, 0x22, 1, 0, 0)).stalled);
  rig.configure();  // and it enumerates again
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::configured);
}

// Each of these must STALL EP0 (and the next request must work again).
TEST(UsbControl, UnsupportedAndMalformedRequestsStall) {
  Rig rig;
  rig.configure();
  const std::vector<std::pair<const char*, Bytes>> cases = {
      {"device qualifier (full speed only)", getDescriptor(type::device_qualifier, 0, 10)},
      {"other speed configuration", getDescriptor(type::other_speed_configuration, 0, 9)},
      {"string index 4", getDescriptor(type::string, 4, 255, 0x0409)},
      {"string in German", getDescriptor(type::string, 1, 255, 0x0407)},
      {"configuration index 1", getDescriptor(type::configuration, 1, 9)},
      {"device descriptor with wIndex", getDescriptor(type::device, 0, 18, 3)},
      {"descriptor type 0", getDescriptor(0, 0, 18)},
      {"interface descriptor", getDescriptor(type::interface, 0, 9)},
      {"GET_DESCRIPTOR host-to-device", setupPacket(kOut, req::get_descriptor, 0x0100, 0, 0)},
      {"GET_DESCRIPTOR to an interface", setupPacket(kIn | kStandardInterface, req::get_descriptor, 0x2200, 0, 64)},
      {"SET_ADDRESS 128", setupPacket(kOut, req::set_address, 128, 0, 0)},
      {"SET_ADDRESS when configured", setupPacket(kOut, req::set_address, 3, 0, 0)},
      {"SET_ADDRESS device-to-host", setupPacket(kIn, req::set_address, 3, 0, 0)},
      {"SET_CONFIGURATION 2", setupPacket(kOut, req::set_configuration, 2, 0, 0)},
      {"SET_CONFIGURATION 0x101", setupPacket(kOut, req::set_configuration, 0x101, 0, 0)},
      {"SET_CONFIGURATION with data", setupPacket(kOut, req::set_configuration, 1, 0, 4)},
      {"GET_CONFIGURATION host-to-device", setupPacket(kOut, req::get_configuration, 0, 0, 1)},
      {"SET_DESCRIPTOR", setupPacket(kOut, req::set_descriptor, 0x0100, 0, 18)},
      {"SYNCH_FRAME", setupPacket(kIn | kStandardEndpoint, req::synch_frame, 0, 0x81, 2)},
      {"unknown standard request", setupPacket(kIn, 0x55, 0, 0, 8)},
      {"reserved request type", setupPacket(0xE0, 0, 0, 0, 2)},
      {"reserved recipient", setupPacket(kIn | 0x1F, req::get_status, 0, 0, 2)},
      {"vendor request", setupPacket(0xC0, 0x01, 0, 0, 64)},
      {"remote wakeup (not offered)", setupPacket(kOut, req::set_feature, 1, 0, 0)},
      {"test mode", setupPacket(kOut, req::set_feature, 2, 0x0100, 0)},
      {"halt of an endpoint that does not exist", setupPacket(kStandardEndpoint, req::set_feature, 0, 0x83, 0)},
      {"halt of EP0", setupPacket(kStandardEndpoint, req::set_feature, 0, 0x00, 0)},
      {"status of an endpoint that does not exist", setupPacket(kIn | kStandardEndpoint, req::get_status, 0, 0x02, 2)},
      {"status of interface 2", setupPacket(kIn | kStandardInterface, req::get_status, 0, 2, 2)},
      {"status with wLength 64", setupPacket(kIn, req::get_status, 0, 0, 64)},
      {"GET_INTERFACE 5", setupPacket(kIn | kStandardInterface, req::get_interface, 0, 5, 1)},
      {"SET_LINE_CODING with 200 bytes", setupPacket(kClassInterface, 0x20, 0, 0, 200)},
      {"SET_LINE_CODING device-to-host", setupPacket(kIn | kClassInterface, 0x20, 0, 0, 7)},
      {"GET_LINE_CODING host-to-device", setupPacket(kClassInterface, 0x21, 0, 0, 0)},
      {"GET_LINE_CODING of the data interface", setupPacket(kIn | kClassInterface, 0x21, 0, 1, 7)},
      {"SET_CONTROL_LINE_STATE to the device", setupPacket(0x20, 0x22, 1, 0, 0)},
      {"SET_CONTROL_LINE_STATE bit 2", setupPacket(kClassInterface, 0x22, 4, 0, 0)},
      {"unknown CDC request", setupPacket(kClassInterface, 0x42, 0, 0, 0)},
      {"SEND_ENCAPSULATED_COMMAND", setupPacket(kClassInterface, 0x00, 0, 0, 8)},
  };
  uint32_t stalls = rig.cdc.device().stalledRequests();
  for (const auto& [name, setup] : cases) {
    const usb::SetupPacket packet = usb::SetupPacket::parse(setup.data());
    Bytes data(packet.deviceToHost() ? 0 : packet.length, 0);
    if (!packet.deviceToHost() && packet.length > 64) {
      // The device must refuse the data stage at once (it could not hold it).
      rig.endpoints.stalled.clear();
      rig.cdc.device().onSetup(setup.data());
      EXPECT_TRUE(rig.endpoints.controlStalled()) << name;
      EXPECT_FALSE(rig.endpoints.armed.count(0x00)) << name;
    } else {
      EXPECT_TRUE(rig.host.control(setup, data).stalled) << name;
    }
    EXPECT_EQ(rig.cdc.device().stalledRequests(), ++stalls) << name;
    // The next request works: a stall lasts until the next SETUP.
    EXPECT_EQ(rig.host.control(setupPacket(kIn, req::get_configuration, 0, 0, 1)).data, (Bytes{1})) << name;
  }
  EXPECT_EQ(rig.cdc.device().state(), usb::UsbDevice::State::configured);
}

TEST(UsbControl, InvalidLineCodingIsRefusedAndKeepsTheOldOne) {
  Rig rig;
  rig.configure();
  const Bytes setup = setupPacket(kClassInterface, 0x20, 0, 0, 7);
  EXPECT_TRUE(rig.host.control(setup, Bytes{0, 0, 0, 0, 0, 0, 8}).stalled) << "0 baud";
  EXPECT_TRUE(rig.host.control(setup, Bytes{0x80, 0x25, 0, 0, 3, 0, 8}).stalled) << "stop bits 3";
  EXPECT_TRUE(rig.host.control(setup, Bytes{0x80, 0x25, 0, 0, 0, 5, 8}).stalled) << "parity 5";
  EXPECT_TRUE(rig.host.control(setup, Bytes{0x80, 0x25, 0, 0, 0, 0, 9}).stalled) << "9 data bits";
  EXPECT_TRUE(rig.host.control(setupPacket(kClassInterface, 0x20, 0, 0, 6), Bytes(6, 1)).stalled) << "6 bytes";
  EXPECT_EQ(rig.cdc.lineCoding().baud, 115200u);
  EXPECT_FALSE(rig.host.control(setup, Bytes{0x80, 0x25, 0, 0, 2, 2, 7}).stalled);  // 9600 7E2
  EXPECT_EQ(rig.cdc.lineCoding().baud, 9600u);
  EXPECT_EQ(rig.cdc.lineCoding().parity, 2);
  EXPECT_EQ(rig.cdc.lineCoding().stop_bits, 2);
  EXPECT_EQ(rig.cdc.lineCoding().data_bits, 7);
  EXPECT_FALSE(rig.host.control(setupPacket(kClassInterface, 0x23, 0xFFFF, 0, 0)).stalled) << "SEND_BREAK acked";
  EXPECT_EQ(rig.cdc.breaks(), 1u);
}

TEST(UsbControl, DataStageLongerThanAnnouncedStalls) {
  Rig rig;
  rig.configure();
  const Bytes setup = setupPacket(kClassInterface, 0x20, 0, 0, 7);
  rig.cdc.device().onSetup(setup.data());
  ASSERT_TRUE(rig.endpoints.armed.count(0x00));
  const Bytes too_long(20, 1);
  rig.cdc.device().onOutData(0, too_long.data(), too_long.size());
  EXPECT_TRUE(rig.endpoints.controlStalled());
  EXPECT_EQ(rig.cdc.lineCoding().baud, 115200u);
}

// Random SETUP packets and stray events never make the device overrun a buffer, send more than
// wLength or a packet larger than 64 B (the fake fails the test on any of these), and it still
// enumerates afterwards.
TEST(UsbControl, HostileSetupPacketsNeverOverrun) {
  Rig rig;
  rig.configure();
  std::mt19937 random(4);
  // Valid requests with none, one or two bytes replaced by random ones: every check gets reached.
  const std::vector<Bytes> valid = {
      getDescriptor(type::device, 0, 64), getDescriptor(type::configuration, 0, 255),
      getDescriptor(type::string, 3, 255, 0x0409), getDescriptor(type::string, 0, 255),
      setupPacket(kIn, req::get_status, 0, 0, 2), setupPacket(kIn | kStandardEndpoint, req::get_status, 0, 0x81, 2),
      setupPacket(kIn, req::get_configuration, 0, 0, 1), setupPacket(kOut, req::set_configuration, 1, 0, 0),
      setupPacket(kStandardEndpoint, req::clear_feature, 0, 0x01, 0),
      setupPacket(kIn | kStandardInterface, req::get_interface, 0, 1, 1),
      setupPacket(kClassInterface, 0x20, 0, 0, 7), setupPacket(kIn | kClassInterface, 0x21, 0, 0, 7),
      setupPacket(kClassInterface, 0x22, 3, 0, 0), setupPacket(kClassInterface, 0x23, 100, 0, 0)};
  for (int i = 0; i < 20000; ++i) {
    Bytes setup = valid[random() % valid.size()];
    for (int changes = static_cast<int>(random() % 3); changes > 0; --changes)
      setup[random() % setup.size()] = static_cast<uint8_t>(random());
    const usb::SetupPacket packet = usb::SetupPacket::parse(setup.data());
    if (!packet.deviceToHost() && packet.length > 64) {
      rig.cdc.device().onSetup(setup.data());  // refused before the data stage (checked above)
      continue;
    }
    Bytes data(packet.deviceToHost() ? 0 : packet.length, static_cast<uint8_t>(random()));
    rig.host.control(setup, data);
    if (i % 97 == 0) {  // stray completions and packets out of any stage
      rig.cdc.device().onInComplete(0);
      rig.cdc.device().onOutData(0, data.data(), std::min<size_t>(data.size(), 64));
    }
    if (::testing::Test::HasFailure()) FAIL() << "at packet " << i;
    if (rig.cdc.device().state() != usb::UsbDevice::State::configured) rig.configure();
  }
  // Both outcomes happened many times (the random packets are not all refused).
  EXPECT_GT(rig.cdc.device().stalledRequests(), 2000u);
  EXPECT_LT(rig.cdc.device().stalledRequests(), 18000u);
  rig.configure();
  checkConfiguration(rig.host.control(getDescriptor(type::configuration, 0, 255)).data);
}

}  // namespace
}  // namespace rams::test
