#pragma once
// Test doubles for the gateway system tests: a device on a pseudo-terminal (reachable through a symlink, like
// /dev/serial/by-id/...), a scripted WebSocket server, and the real rams-gateway process.
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "rams/proto/device_messages.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host::test {

/// Polls `condition` until true or the timeout passes.
bool waitUntil(const std::function<bool()>& condition, std::chrono::milliseconds timeout);

/// The angle the fake device sends for sample number `index`, so receivers can check values exactly.
inline float angleOf(std::uint64_t index) { return static_cast<float>(index % 100000) * 1e-5f; }
/// Inverse of angleOf for the values that arrive (as double).
std::uint64_t indexOf(double angle_rad);

enum class CommandAnswer { ack, nack_busy, silent };

class FakeDevice {
 public:
  FakeDevice(std::filesystem::path link, std::string serial);
  ~FakeDevice();
  void plug();    // new pseudo-terminal, symlink pointed at it
  void unplug();  // close the pty (reads on the gateway side fail), remove the symlink
  /// Sends `count` measurements, numbered from the device's running sample counter, 8 per frame, 1 kHz device time.
  void sendMeasurements(std::size_t count);
  /// Sends the bytes of one measurement frame with one bit flipped (it must be rejected) and counts its samples
  /// as not expected.
  void sendCorruptedFrame();
  void sendGarbage(std::size_t bytes);
  /// What the kernel does when the last holder of a real serial port dies: clear the gateway's TIOCEXCL.
  /// (The fixture itself keeps the pty slave open, so a killed gateway is not the last holder here.)
  void releaseExclusive();
  void sendCalibrationResult(bool accepted);
  /// The device restarts: its clock starts again from boot time (the gateway must report a device_reset).
  void restart();
  void setAnswer(CommandAnswer answer) { answer_ = answer; }
  std::uint64_t nextSample() const { return next_sample_; }
  std::uint64_t commandsReceived() const { return commands_received_; }
  const std::filesystem::path& link() const { return link_; }

 private:
  void writeAll(const std::uint8_t* data, std::size_t size);
  void reader();
  void sendHello();
  template <class Message> void send(const Message& message, std::uint64_t device_time_us);

  std::filesystem::path link_;
  std::string serial_;
  std::mutex mutex_;  // guards master_ and writes
  int master_ = -1;
  int slave_ = -1;
  std::atomic<bool> running_{false};
  std::thread reader_;
  std::atomic<CommandAnswer> answer_{CommandAnswer::ack};
  std::uint64_t next_sample_ = 0;
  std::uint64_t first_sample_since_boot_ = 0;
  std::uint64_t deviceTimeUs() const { return boot_us_ + (next_sample_ - first_sample_since_boot_) * 1000; }
  std::uint16_t sequence_ = 0;
  std::uint64_t boot_us_ = 1'000'000;
  std::atomic<std::uint64_t> commands_received_{0};
};

struct ReceivedCommandResult {
  std::string id;
  proto::json::CommandState state;
  std::string code;
};

class ScriptedServer {
 public:
  explicit ScriptedServer(std::string token = "secret");
  ~ScriptedServer();
  /// Listens (again) on the same port as before, or an ephemeral one the first time.
  void start();
  /// Closes the listener and every connection (the server "goes down"); received data is kept.
  void stop();
  unsigned short port() const { return port_; }
  std::string url() const { return "ws://127.0.0.1:" + std::to_string(port_) + "/gateway"; }
  void setAcking(bool acking) { acking_ = acking; }
  /// Every message that arrives is thrown away unprocessed, as if lost with a connection about to die.
  void setDiscarding(bool discarding) { discarding_ = discarding; }
  /// Every batch is answered with an error on field "seq" and not stored, as a server below its disk reserve does.
  void setRefusingStorage(bool refusing) { refusing_storage_ = refusing; }
  /// The server holds the device's batches up to `seq` already, as if another instance had stored them in a shared
  /// database: its welcome says so, and its acks count from there.
  void setCommitted(const std::string& device, std::uint64_t seq);
  void sendCommand(const proto::json::Command& command);

  // Snapshots (thread-safe).
  std::size_t uniqueSamples(const std::string& device);
  std::vector<std::uint64_t> sampleIndices(const std::string& device);  // in seq order
  std::vector<std::uint64_t> sampleIndices(const std::string& device, std::uint64_t max_seq);  // of seqs <= max_seq
  std::vector<std::uint64_t> seqsInFirstArrivalOrder(const std::string& device);
  std::uint64_t duplicateBatches();
  std::uint64_t helloCount();
  std::uint64_t rejectedHellos();
  std::uint64_t droppedReported(const std::string& device);
  /// Events received, without repeats: a resent event is identical (same t_ns), as the real server must also see.
  std::vector<proto::json::Event> events();
  std::uint64_t repeatedEvents();
  std::vector<ReceivedCommandResult> commandResults();
  std::uint64_t deviceHellos();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string token_;
  unsigned short port_ = 0;
  std::atomic<bool> acking_{true};
  std::atomic<bool> discarding_{false};
  std::atomic<bool> refusing_storage_{false};
};

using test_support::ChildProcess;

/// The real rams-gateway.
class GatewayProcess : public ChildProcess {
 public:
  GatewayProcess(std::vector<std::string> args, std::filesystem::path log);
};

/// GET path from 127.0.0.1:port; empty on failure.
std::string httpGet(unsigned short port, const std::string& path);
/// A currently free loopback TCP port.
unsigned short freePort();

}  // namespace rams::host::test
