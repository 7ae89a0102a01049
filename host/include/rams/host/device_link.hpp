#pragma once
// A link to one RAMS device over a byte stream: serial port (termios raw), pseudo-terminal, or TCP
// ("tcp:HOST:PORT", e.g. QEMU's -serial tcp:...). Reads and decodes frames (rams::proto::FrameDecoder), writes
// commands through a bounded queue, and when the device disappears keeps retrying with backoff, so the owner
// only sees onLinkUp / onFrame / onLinkDown. Reused by rams-gateway, and meant for ramsctl and the server's
// direct USB attach. Single-threaded: all calls and callbacks on the io_context's thread.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/posix/stream_descriptor.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>
#include <vector>

#include "rams/host/backoff.hpp"
#include "rams/host/result.hpp"
#include "rams/proto/frame_codec.hpp"

namespace rams::host {

struct DeviceLinkOptions {
  std::string path;                                ///< device path, or tcp:HOST:PORT
  unsigned baud = 115200;                          ///< serial baud rate, bit/s (ignored by USB CDC and pty)
  std::chrono::milliseconds retry_min{200};        ///< first reopen delay
  std::chrono::milliseconds retry_max{5000};       ///< largest reopen delay
  std::chrono::milliseconds connect_timeout{3000}; ///< TCP connect timeout
  std::size_t max_queued_frames = 32;              ///< command frames waiting to be written, at most
};

class DeviceLink;

class DeviceLinkHandler {
 public:
  virtual void onLinkUp(DeviceLink& link) = 0;
  virtual void onLinkDown(DeviceLink& link, const std::string& reason) = 0;
  /// One valid frame; frame.payload is valid only during the call.
  virtual void onFrame(DeviceLink& link, const proto::DecodedFrame& frame) = 0;
  /// Called after every chunk read from the device has been decoded (a natural point to batch).
  virtual void onChunkDecoded(DeviceLink&) {}

 protected:
  ~DeviceLinkHandler() = default;
};

class DeviceLink {
 public:
  DeviceLink(boost::asio::io_context& io, DeviceLinkOptions options, DeviceLinkHandler& handler);
  DeviceLink(const DeviceLink&) = delete;
  DeviceLink& operator=(const DeviceLink&) = delete;

  /// Opens, reads and reopens until stop(). Spawn it once.
  boost::asio::awaitable<void> run();
  void stop();

  /// Encodes and queues one command frame (sequence assigned here). Returns the sequence, or nullopt when the
  /// link is down, the queue is full or the message does not encode.
  template <class Message>
  std::optional<std::uint16_t> send(const Message& message) {
    proto::FrameHeader header;
    header.sequence = next_sequence_;
    std::vector<std::uint8_t> frame(proto::kMaxFrameSize);
    const std::size_t size = proto::encodeFrame(header, message, frame.data(), frame.size());
    if (size == 0) return std::nullopt;
    frame.resize(size);
    if (!queueFrame(std::move(frame))) return std::nullopt;
    return next_sequence_++;
  }

  const std::string& path() const { return options_.path; }
  bool isUp() const { return up_; }
  const proto::DecoderStats& stats() const { return decoder_.stats(); }
  std::uint64_t bytesReceived() const { return bytes_received_; }
  std::uint64_t reopenCount() const { return opens_; }
  std::uint64_t framesRejectedQueueFull() const { return rejected_writes_; }

 private:
  boost::asio::awaitable<Result<void>> open();  // or why not
  boost::asio::awaitable<std::string> readLoop();
  bool queueFrame(std::vector<std::uint8_t> frame);
  void writeNext();
  void closeStream();

  boost::asio::io_context& io_;
  DeviceLinkOptions options_;
  DeviceLinkHandler& handler_;
  Backoff backoff_;
  boost::asio::steady_timer retry_timer_;
  std::optional<boost::asio::posix::stream_descriptor> serial_;
  std::optional<boost::asio::ip::tcp::socket> tcp_;
  proto::FrameDecoder decoder_;
  std::deque<std::vector<std::uint8_t>> write_queue_;
  bool writing_ = false;
  bool up_ = false;
  bool stopped_ = false;
  std::uint64_t generation_ = 0;  // distinguishes completions of a previous open
  std::uint16_t next_sequence_ = 1;
  std::uint64_t bytes_received_ = 0;
  std::uint64_t opens_ = 0;
  std::uint64_t rejected_writes_ = 0;
};

}  // namespace rams::host
