// The simulated device's end of the link: a pseudo-terminal (what a USB CDC device looks like to the
// gateway) or a TCP port on 127.0.0.1, plus a settings flash kept in a file. Non-blocking throughout.
#pragma once
#include <cstddef>
#include <cstdint>
#include <deque>
#include <random>
#include <string>
#include <vector>

#include "rams/app/byte_ring.hpp"
#include "rams/app/platform.hpp"

namespace rams::device_sim {

// The application's ByteLink; bytes move to and from the operating system in pump().
class HostLink final : public app::ByteLink {
 public:
  ~HostLink();
  // Opens a pty; returns false with `error` set on failure. path() is the slave device to open.
  // A non-empty `stable_link` becomes a symlink to it (a stale one is replaced; removed again by the
  // destructor if it still points at this pty), like udev's /dev/serial/by-id names.
  bool openPty(const std::string& stable_link, std::string& error);
  // Listens on 127.0.0.1:port (0 = any free port); one client at a time.
  bool listenTcp(uint16_t port, std::string& error);
  const std::string& path() const { return path_; }
  uint16_t port() const { return port_; }

  size_t write(const uint8_t* data, size_t size) override {
    const size_t taken = transmit_.write(data, size);
    accepted_ += taken;
    return taken;
  }
  size_t writeSpace() const override { return transmit_.space(); }
  size_t read(uint8_t* data, size_t capacity) override { return receive_.read(data, capacity); }

  // Every byte the application sends has one random bit flipped with probability `fraction` (seeded).
  void corruptBytes(double fraction, uint64_t seed);
  // Moves bytes between the rings and the OS; `noise` bytes are written to the line in between.
  void pump(const std::vector<uint8_t>& noise);
  // Pumps until everything queued reached the OS (for a pty: was read by the other side) or
  // `timeout_ms` passed; returns the bytes left.
  size_t flush(int timeout_ms);

  // The application queued `frames` measurement frames with `samples` samples since the last call:
  // they count as sent once their last byte reached the OS (not when dropped for want of a reader).
  void noteMeasurements(uint32_t frames, uint32_t samples);
  struct Delivery {
    uint64_t measurement_frames = 0;
    uint64_t measurement_samples = 0;
    uint64_t corrupted_bytes = 0;
  };
  const Delivery& delivery() const { return delivery_; }
  // True once after a TCP client was accepted (the application then says hello again).
  bool takeNewConnection() {
    const bool fresh = new_connection_;
    new_connection_ = false;
    return fresh;
  }
  // True while a gateway is connected (TCP) or always (pty: nobody can tell).
  bool connected() const { return client_fd_ >= 0; }
  // Bytes lost because nobody read them in time (the OS buffer and the ring were full).
  uint64_t droppedBytes() const { return dropped_; }

 private:
  void acceptClient();
  void closeClient();
  void moveToPending();
  // `count` bytes left the link: written to the OS (`sent`) or dropped.
  void settle(size_t count, bool sent);
  struct Marker {
    uint64_t end;  // stream position just after the measurement frames' last byte
    uint32_t frames, samples;
  };
  app::ByteRing<16384> transmit_;
  std::vector<uint8_t> pending_;  // taken from transmit_, not yet accepted by the OS
  app::ByteRing<4096> receive_;
  int listen_fd_ = -1;
  int client_fd_ = -1;    // pty master or TCP client
  int pty_slave_fd_ = -1; // kept open so the master never sees EIO when the gateway closes the pty
  bool tcp_ = false;
  bool new_connection_ = false;
  std::string path_;
  uint16_t port_ = 0;
  uint64_t dropped_ = 0;
  std::string stable_link_;
  double corrupt_fraction_ = 0;
  std::mt19937_64 corrupt_random_;
  uint64_t accepted_ = 0;  // bytes the application has queued, ever
  uint64_t settled_ = 0;   // of those, bytes that left (sent or dropped)
  std::deque<Marker> markers_;
  Delivery delivery_;
};

// Two settings slots in a file (or only in memory when the path is empty), written through.
class FileFlash final : public app::SettingsFlash {
 public:
  static constexpr size_t kSlotSize = 4096;
  explicit FileFlash(std::string path);
  size_t slotSize() const override { return kSlotSize; }
  bool erase(int slot) override;
  bool program(int slot, size_t offset, const uint8_t* data, size_t size) override;
  bool read(int slot, size_t offset, uint8_t* data, size_t size) const override;

 private:
  bool store();
  std::string path_;
  std::vector<uint8_t> bytes_;
};

}  // namespace rams::device_sim
