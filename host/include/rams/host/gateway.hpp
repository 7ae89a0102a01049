#pragma once
// The gateway proper: device links in, durable outbox, uplink out, commands down and their results back up.
// Measurements become outbox batches (UTC-stamped) before anything is sent; device faults, resets and drops
// become durable events; device hello, status, calibration progress and command results go as control messages.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <list>
#include <memory>
#include <optional>
#include <string>

#include "rams/host/gateway_config.hpp"
#include "rams/host/device_link.hpp"
#include "rams/host/outbox.hpp"
#include "rams/host/time_mapper.hpp"
#include "rams/host/uplink.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host {

/// Longest wait for a calibration result after the device acknowledged start_calibration (an operator moves
/// the surface through three positions meanwhile).
inline constexpr std::chrono::minutes kCalibrationResultTimeout{15};
/// Measurements are committed to the outbox at least this often (and whenever a batch is full).
inline constexpr std::chrono::milliseconds kBatchInterval{20};
/// Measurements wait at most this long for the time estimate to settle (TimeMapper::settled) before they are
/// mapped and committed anyway: a burst of frames that waited in the serial link is read within milliseconds.
inline constexpr std::chrono::milliseconds kMaxTimeHold{100};
/// Measurements held while a device's serial number is unknown (before its hello), at most.
inline constexpr std::size_t kMaxSamplesBeforeHello = 4096;

class Gateway final : public DeviceLinkHandler, public UplinkHandler {
 public:
  Gateway(boost::asio::io_context& io, GatewayConfig config);
  ~Gateway();

  /// Spawns the device links, the uplink and the housekeeping ticker on the io_context.
  void start();
  /// Flushes pending measurements, reports pending commands failed, closes the uplink and stops all loops;
  /// `finished` runs once every loop has ended (then io_context::run() can return).
  void stop(std::function<void()> finished = {});

  /// JSON snapshot for GET /status.
  std::string statusJson() const;
  /// Prometheus text for GET /metrics.
  std::string metricsText() const;

  Outbox& outbox() { return outbox_; }

 private:
  struct Device {
    std::unique_ptr<DeviceLink> link;
    std::string serial;  // empty until the first hello
    std::optional<proto::json::DeviceHello> hello;
    TimeMapper time;
    proto::json::MeasurementColumns pending;  // not yet in the outbox; t_ns set from pending_device_us at flush
    std::vector<std::uint64_t> pending_device_us;  // device time of each pending measurement, µs
    std::uint64_t dropped_before_hello = 0;
    std::uint64_t measurements = 0;
    std::uint64_t raw_imu_frames = 0;
    std::uint64_t resets = 0;
    std::int64_t last_frame_utc_ns = 0;
    std::chrono::steady_clock::time_point oldest_pending{};
    std::string proposal_command_id;  // the calibrate command whose proposal waits for an answer
  };
  struct PendingCommand {
    std::string id;
    Device* device;
    proto::json::CommandKind kind;
    std::uint16_t sequence;
    bool acknowledged = false;
    std::chrono::steady_clock::time_point deadline;
  };

  void onLinkUp(DeviceLink& link) override;
  void onLinkDown(DeviceLink& link, const std::string& reason) override;
  void onFrame(DeviceLink& link, const proto::DecodedFrame& frame) override;
  void onChunkDecoded(DeviceLink& link) override;
  void onUplinkConnected() override;
  void onUplinkDisconnected(const std::string& reason) override;
  void onCommand(const proto::json::Command& command) override;

  Device& deviceOf(const DeviceLink& link);
  void handleHello(Device& device, const proto::DecodedFrame& frame);
  void handleMeasurement(Device& device, const proto::DecodedFrame& frame);
  void handleCalibrationResult(Device& device, const proto::CalibrationResult& result);
  void handleCommandAnswer(Device& device, std::uint16_t sequence, bool ok, std::uint8_t result);
  // Maps the pending measurements' device times to UTC and appends them to the outbox; waits (returns) while the
  // time estimate is not settled, at most kMaxTimeHold, unless forced (the estimate is about to be reset, the
  // link went down, or the gateway stops).
  void flush(Device& device, bool force = false);
  void durableEvent(Device& device, proto::json::EventKind kind, std::string code, std::uint64_t count,
                    std::string message);
  void commandResult(const std::string& id, const std::string& device, proto::json::CommandState state,
                     std::string code, std::string message);
  void sendStatus(const Device& device);
  PendingCommand* activeCalibration(Device& device);
  boost::asio::awaitable<void> housekeeping();
  void spawn(boost::asio::awaitable<void> loop, std::string name);

  boost::asio::io_context& io_;
  GatewayConfig config_;
  Outbox outbox_;
  std::list<Device> devices_;
  std::optional<Uplink> uplink_;
  std::list<PendingCommand> commands_;
  boost::asio::steady_timer ticker_;
  bool stopped_ = false;
  std::size_t running_loops_ = 0;
  std::function<void()> finished_;
  std::uint64_t commands_received_ = 0;
  std::uint64_t commands_timed_out_ = 0;
  // Appends that failed (disk full, I/O error) or were refused below the reserve: logged when it starts, every
  // kLossSummaryInterval while it lasts, and when it ends; every lost measurement is counted by the outbox.
  bool disk_low_ = false;
  std::string append_failure_;  // empty while appends work
  std::uint64_t lost_while_failing_ = 0;
  std::chrono::steady_clock::time_point last_loss_summary_{};
  void appendFailed(const Device& device, std::size_t count, const std::string& reason);
  void appendWorked();
  bool belowReserve();  // statvfs of the outbox's directory, at most every 500 ms
  std::chrono::steady_clock::time_point free_checked_{};
  bool below_reserve_ = false;
};

}  // namespace rams::host
