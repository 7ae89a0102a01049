#pragma once
// One RAMS device opened by a ramsctl field command, through host/'s DeviceLink (the gateway's one way to open
// a port: serial device, pseudo-terminal or tcp:HOST:PORT). Blocking calls with deadlines for a command-line tool;
// SIGINT/SIGTERM end any wait (interrupted()) so a command can tidy up (restore settings, commit a file).
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "rams/proto/device_messages.hpp"
#include "rams/proto/frame_codec.hpp"
#include "rams/host/codec.hpp"
#include "rams/host/result.hpp"

namespace rams::ramsctl {

class DeviceSession {
 public:
  /// Installs the SIGINT/SIGTERM handlers; nothing is opened yet.
  explicit DeviceSession(std::string port);
  ~DeviceSession();
  DeviceSession(const DeviceSession&) = delete;
  DeviceSession& operator=(const DeviceSession&) = delete;

  /// Opens the port and waits for the device's hello; the error names the port.
  host::Result<void> open(std::chrono::milliseconds timeout);
  const proto::Hello& hello() const;
  /// Asks for a fresh hello and waits for it (after the device changed its settings). False on timeout.
  bool refreshHello(std::chrono::milliseconds timeout);

  /// The device's answer to one command.
  struct Answer {
    bool answered = false;  ///< false: no ack/nack before the deadline (or the link went down, or interrupted)
    bool ok = false;        ///< ack
    std::uint8_t result = 0;///< nack ResultCode
    std::string describe() const;  ///< "ok", "no answer", or the nack reason in words
  };
  Answer command(const proto::StartCalibration& message, std::chrono::milliseconds timeout);
  Answer command(const proto::CancelCalibration& message, std::chrono::milliseconds timeout);
  Answer command(const proto::SetZero& message, std::chrono::milliseconds timeout);
  Answer command(const proto::SetAxis& message, std::chrono::milliseconds timeout);
  Answer command(const proto::SetConfig& message, std::chrono::milliseconds timeout);
  Answer command(const proto::AcceptCalibration& message, std::chrono::milliseconds timeout);
  Answer command(const proto::DiscardCalibration& message, std::chrono::milliseconds timeout);

  /// Every frame the device sends goes here (besides the session's own bookkeeping).
  void onFrame(std::function<void(const proto::DecodedFrame&)> handler);
  /// Runs until `done` returns true (checked after every read), the timeout passes, or a signal arrives.
  /// Returns true when `done` said so.
  bool runUntil(std::chrono::milliseconds timeout, const std::function<bool()>& done);

  bool interrupted() const;
  bool linkUp() const;
  const proto::DecoderStats& stats() const;
  const std::string& port() const { return port_; }

 private:
  struct Impl;
  template <class Message> Answer sendAndWait(const Message& message, std::chrono::milliseconds timeout);
  std::string port_;
  std::unique_ptr<Impl> impl_;
};

/// Text of a fixed-size text field in a frame (up to the first NUL).
inline std::string fieldText(const proto::TextField& field) { return host::toString(field); }
/// Device time of sample `offset_us` in a frame, s since the device booted.
inline double deviceSeconds(const proto::DecodedFrame& frame, std::uint32_t offset_us) {
  return static_cast<double>(frame.header.device_time_us + offset_us) * 1e-6;
}

}  // namespace rams::ramsctl
