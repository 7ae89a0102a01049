#pragma once
// The gateway loop: device links in, durable outbox, uplink out, commands down and their results back up; run by
// rams-gateway and by rams-server --device. It routes each device frame: measurements to the Batcher (UTC-stamped
// outbox batches before anything is sent), faults, resets and drops to durable events, hello, status,
// calibration progress and results (translate.hpp) to control messages, acks and nacks to the CommandTracker.
// statusJson() and metricsText() are in gateway_status.cpp.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/steady_timer.hpp>
#include <chrono>
#include <functional>
#include <list>
#include <memory>
#include <optional>
#include <string>

#include "rams/host/batcher.hpp"
#include "rams/host/command_tracker.hpp"
#include "rams/host/gateway_config.hpp"
#include "rams/host/device_link.hpp"
#include "rams/host/outbox.hpp"
#include "rams/host/time_mapper.hpp"
#include "rams/host/uplink.hpp"
#include "rams/proto/json/messages.hpp"

namespace rams::host {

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
    MeasurementBuffer buffer;  // measurements not yet in the outbox
    std::uint64_t measurements = 0;
    std::uint64_t raw_imu_frames = 0;
    std::uint64_t resets = 0;
    std::int64_t last_frame_utc_ns = 0;
    std::string proposal_command_id;  // the calibrate command whose proposal waits for an answer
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
  // The device's pending measurements into the outbox (Batcher::flush); force: the estimate is about to be
  // reset, the link went down, or the gateway stops.
  void flush(Device& device, bool force = false);
  void durableEvent(Device& device, proto::json::EventKind kind, std::string code, std::uint64_t count,
                    std::string message);
  void commandResult(const CommandOutcome& outcome);
  void sendStatus(const Device& device);
  boost::asio::awaitable<void> housekeeping();
  void spawn(boost::asio::awaitable<void> loop, std::string name);

  boost::asio::io_context& io_;
  GatewayConfig config_;
  Outbox outbox_;
  std::list<Device> devices_;
  std::optional<Uplink> uplink_;
  Batcher batcher_;
  CommandTracker commands_;
  boost::asio::steady_timer ticker_;
  bool stopped_ = false;
  std::size_t running_loops_ = 0;
  std::function<void()> finished_;
  std::uint64_t commands_received_ = 0;
};

}  // namespace rams::host
