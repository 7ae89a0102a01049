#include "rams/host/gateway.hpp"

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <cmath>

#include "rams/host/heap.hpp"
#include "rams/host/log.hpp"
#include "rams/host/translate.hpp"
#include "rams/proto/code_names.hpp"
#include "rams/proto/json/codec.hpp"

namespace rams::host {

namespace asio = boost::asio;
namespace json = proto::json;

namespace {
constexpr const char* kLog = "gateway";

}  // namespace

Gateway::Gateway(asio::io_context& io, GatewayConfig config)
    : io_(io),
      config_(std::move(config)),
      outbox_(OutboxOptions{config_.outbox_path, config_.outbox_max_bytes, config_.outbox_sync_full,
                            [](const std::string& device, std::uint64_t seq) {
                              return json::serialize(json::MeasurementBatch{device, seq, {}});
                            }}),
      batcher_(outbox_, config_),
      ticker_(io) {
  // Process-wide (heap.hpp): a Gateway is what its process is for, as in the gateway benchmark.
  if (!keepFreedHeap()) logWarning("heap_settings_refused", "mallopt failed: the heap is trimmed at every free");
  for (const auto& path : config_.devices) {
    auto& device = devices_.emplace_back();
    DeviceLinkOptions options;
    options.path = path;
    options.baud = config_.baud;
    options.retry_min = config_.device_retry_min;
    options.retry_max = config_.device_retry_max;
    options.connect_timeout = config_.uplink.connect_timeout;
    device.link = std::make_unique<DeviceLink>(io_, options, *this);
  }
  if (!config_.uplink.servers.empty()) uplink_.emplace(io_, config_.uplink, outbox_, *this);
  logInfo(kLog, "outbox " + config_.outbox_path + " holds " + std::to_string(outbox_.storedMeasurements()) +
                    " measurements in " + std::to_string(outbox_.storedBatches()) + " batches (" +
                    std::to_string(outbox_.storedBytes()) + " of " + std::to_string(config_.outbox_max_bytes) +
                    " bytes)");
}

Gateway::~Gateway() = default;

void Gateway::spawn(asio::awaitable<void> loop, std::string name) {
  ++running_loops_;
  asio::co_spawn(io_, std::move(loop), [this, name = std::move(name)](std::exception_ptr error) {
    if (error) {
      try {
        std::rethrow_exception(error);
      } catch (const std::exception& exception) {
        logError(kLog, name + " ended with an error: " + exception.what());
      }
    }
    if (--running_loops_ == 0 && finished_) finished_();
  });
}

void Gateway::start() {
  for (auto& device : devices_) spawn(device.link->run(), "device " + device.link->path());
  if (uplink_) {
    spawn(uplink_->run(), "uplink");
  } else {
    logWarning(kLog, "no --server given: measurements only accumulate in the outbox");
  }
  spawn(housekeeping(), "housekeeping");
}

void Gateway::stop(std::function<void()> finished) {
  if (stopped_) return;
  stopped_ = true;
  finished_ = std::move(finished);
  for (auto& device : devices_) {
    flush(device, true);
    device.link->stop();
  }
  for (const auto& outcome : commands_.failAll("gateway_stopping", "the gateway shut down before the device answered"))
    commandResult(outcome);
  if (uplink_) uplink_->stop();
  ticker_.cancel();
  logInfo(kLog, "stopping; outbox holds " + std::to_string(outbox_.storedMeasurements()) + " measurements");
}

Gateway::Device& Gateway::deviceOf(const DeviceLink& link) {
  for (auto& device : devices_) {
    if (device.link.get() == &link) return device;
  }
  throw std::logic_error("unknown device link");
}

void Gateway::onLinkUp(DeviceLink& link) {
  auto& device = deviceOf(link);
  link.send(proto::GetInfo{});  // the hello names the device
  if (!device.serial.empty()) sendStatus(device);
}

void Gateway::onLinkDown(DeviceLink& link, const std::string& reason) {
  auto& device = deviceOf(link);
  flush(device, true);
  for (const auto& outcome : commands_.failDevice(&link, "device_disconnected",
                                                  "device link went down before the device answered: " + reason))
    commandResult(outcome);
  if (!device.serial.empty()) sendStatus(device);
}

void Gateway::onFrame(DeviceLink& link, const proto::DecodedFrame& frame) {
  auto& device = deviceOf(link);
  device.last_frame_utc_ns = nowNs();
  switch (frame.header.type) {
    case proto::MessageType::hello:
      handleHello(device, frame);
      break;
    case proto::MessageType::measurement:
      handleMeasurement(device, frame);
      break;
    case proto::MessageType::raw_imu:
      ++device.raw_imu_frames;  // raw IMU data is for local recording (ramsctl), not relayed
      break;
    case proto::MessageType::calibration_progress: {
      proto::CalibrationProgress progress;
      if (device.serial.empty() || !proto::decodePayload(frame, progress) || !uplink_) break;
      json::CalibrationProgress out = calibrationProgressToJson(progress);
      out.device = device.serial;
      if (const auto* calibration = commands_.activeCalibration(device.link.get())) out.command_id = calibration->id;
      out.t_ns = nowNs();
      uplink_->sendControl(json::serialize(out), false);
      break;
    }
    case proto::MessageType::calibration_result: {
      proto::CalibrationResult result;
      if (device.serial.empty() || !proto::decodePayload(frame, result)) break;
      handleCalibrationResult(device, result);
      break;
    }
    case proto::MessageType::ack: {
      proto::Ack ack;
      if (proto::decodePayload(frame, ack)) handleCommandAnswer(device, ack.command_sequence, true, 0);
      break;
    }
    case proto::MessageType::nack: {
      proto::Nack nack;
      if (proto::decodePayload(frame, nack))
        handleCommandAnswer(device, nack.command_sequence, false, static_cast<std::uint8_t>(nack.result));
      break;
    }
    case proto::MessageType::fault: {
      proto::Fault fault;
      if (!proto::decodePayload(frame, fault)) break;
      const std::string message = faultMessage(fault);
      logWarning("device " + (device.serial.empty() ? link.path() : device.serial), "fault: " + message);
      if (!device.serial.empty())
        durableEvent(device, json::EventKind::fault, proto::faultName(fault.code), fault.count, message);
      break;
    }
    default:
      break;  // pong and commands echoed back carry nothing for the server
  }
}

void Gateway::handleCalibrationResult(Device& device, const proto::CalibrationResult& result) {
  json::CalibrationResult out = calibrationResultToJson(result);
  out.device = device.serial;
  const auto* calibration = commands_.activeCalibration(device.link.get());
  // The answer to a proposal (applied, discarded, expired) belongs to the calibration that proposed it.
  if (calibration) {
    out.command_id = calibration->id;
  } else if (out.state != json::CalibrationState::rejected && out.state != json::CalibrationState::proposed) {
    out.command_id = device.proposal_command_id;
  }
  out.t_ns = nowNs();
  logInfo("device " + device.serial, std::string("calibration ") + json::name(out.state) +
                                         (out.state == json::CalibrationState::rejected ? ": " + out.reason : "") +
                                         (out.weak ? " (weak)" : ""));
  if (uplink_) uplink_->sendControl(json::serialize(out), true);
  // Axis, zero and the proposal flag live in the hello: ask for a fresh one so the server's view follows.
  if (out.state != json::CalibrationState::rejected) device.link->send(proto::GetInfo{});
  if (out.state == json::CalibrationState::proposed) {
    device.proposal_command_id = out.command_id;
  } else if (out.state != json::CalibrationState::rejected) {
    device.proposal_command_id.clear();
  }
  // The calibrate command ends with the fit (proposed or rejected; applied from a first-version device, which has
  // no proposals); the answer to a proposal is another command, and a discarded older proposal is not this fit.
  if (calibration && out.state != json::CalibrationState::discarded && out.state != json::CalibrationState::expired) {
    const char* done_text = out.state == json::CalibrationState::applied ? "axis found and in use"
                            : out.weak ? "axis proposed (weak): accept anyway or discard it"
                                       : "axis proposed: accept or discard it";
    commandResult(commands_.finishCalibration(*calibration, out.accepted ? "ok" : out.reason,
                                              out.accepted ? done_text : proto::describe(result.reason)));
  }
}

void Gateway::handleHello(Device& device, const proto::DecodedFrame& frame) {
  proto::Hello hello;
  if (!proto::decodePayload(frame, hello)) return;
  const std::string serial = helloToJson(hello, 0).device;
  if (serial.empty()) {
    logWarning("device " + device.link->path(), "hello without a serial number ignored");
    return;
  }
  if (!device.serial.empty() && device.serial != serial) {
    logWarning("device " + device.link->path(), "serial changed from " + device.serial + " to " + serial +
                                                    " (another device on this port)");
    flush(device, true);
    device.time.reset();
  }
  const bool first = device.serial.empty();
  device.serial = serial;
  if (device.time.wouldReset(frame.header.device_time_us)) flush(device, true);  // mapped before the reset
  if (device.time.observe(frame.header.device_time_us, nowNs())) {
    ++device.resets;
    durableEvent(device, json::EventKind::device_reset, "time_went_back", 0,
                 "device clock went back at hello: the device restarted");
  }
  json::DeviceHello out = helloToJson(hello, nowNs());
  device.hello = out;
  if (first) {
    logInfo("device " + device.link->path(), "is " + serial + " firmware " + out.firmware_version);
    try {
      if (const auto clock = outbox_.storedClock(serial)) device.time.continueFrom(clock->device_us, clock->offset_ns);
    } catch (const std::exception& error) {
      logWarning(kLog, std::string("outbox: no stored clock of ") + serial + ": " + error.what());
    }
    if (const std::uint64_t dropped = device.buffer.dropped_before_hello; dropped > 0) {
      durableEvent(device, json::EventKind::measurements_dropped, "before_hello", dropped,
                   std::to_string(dropped) +
                       " measurements arrived before the device said who it is and did not fit the buffer");
      device.buffer.dropped_before_hello = 0;
    }
    flush(device);
  }
  if (uplink_) {
    uplink_->sendControl(json::serialize(out), false);
    sendStatus(device);
  }
}

void Gateway::handleMeasurement(Device& device, const proto::DecodedFrame& frame) {
  proto::Measurement measurement;
  if (!proto::decodePayload(frame, measurement) || measurement.count == 0) return;
  const std::uint64_t base = frame.header.device_time_us;
  const std::uint64_t last = base + measurement.samples[measurement.count - 1].time_offset_us;
  // What came before a device restart is mapped with the estimate it was measured under.
  if (device.time.wouldReset(last)) flush(device, true);
  if (device.time.observe(last, nowNs())) {
    ++device.resets;
    if (!device.serial.empty())
      durableEvent(device, json::EventKind::device_reset, "time_went_back",
                   0, "device clock went back: the device restarted");
  }
  device.measurements += device.buffer.add(base, measurement, !device.serial.empty());
  if (!device.serial.empty() && device.buffer.size() >= config_.max_batch_measurements) {
    // Held while the time estimate settles, but never more than the before-hello bound.
    flush(device, device.buffer.size() >= kMaxSamplesBeforeHello);
  }
}

void Gateway::onChunkDecoded(DeviceLink&) {}

void Gateway::flush(Device& device, bool force) {
  if (batcher_.flush(device.serial, device.buffer, device.time, force) && uplink_) uplink_->notify();
}

void Gateway::durableEvent(Device& device, json::EventKind kind, std::string code, std::uint64_t count,
                           std::string message) {
  json::Event event;
  event.device = device.serial;
  event.kind = kind;
  event.code = std::move(code);
  event.count = count;
  event.message = std::move(message);
  event.t_ns = nowNs();
  try {
    outbox_.appendEvent(device.serial, json::serialize(event));
  } catch (const std::exception& error) {
    logError(kLog, std::string("outbox event append failed: ") + error.what());
  }
  if (uplink_) uplink_->notify();
}

void Gateway::commandResult(const CommandOutcome& outcome) {
  logInfo("command " + outcome.id, std::string(json::name(outcome.state)) + " " + outcome.code +
                                       (outcome.message.empty() ? "" : ": " + outcome.message));
  if (!uplink_) return;
  json::CommandResult result;
  result.id = outcome.id;
  result.device = outcome.device;
  result.state = outcome.state;
  result.code = outcome.code;
  result.message = outcome.message;
  uplink_->sendControl(json::serialize(result), true);
}

void Gateway::handleCommandAnswer(Device& device, std::uint16_t sequence, bool ok, std::uint8_t result) {
  const auto answered = commands_.answer(device.link.get(), sequence, ok, result, std::chrono::steady_clock::now());
  if (!answered) return;
  commandResult(answered->outcome);
  if (answered->refresh_hello) device.link->send(proto::GetInfo{});
}

void Gateway::onCommand(const json::Command& command) {
  ++commands_received_;
  Device* target = nullptr;
  for (auto& device : devices_) {
    if (device.serial == command.device) target = &device;
  }
  auto fail = [&](const char* code, const std::string& message) {
    commandResult({command.id, command.device, json::CommandState::failed, code, message});
  };
  if (!target) return fail("unknown_device", "no device " + command.device + " on this gateway");
  if (!target->link->isUp()) return fail("device_offline", "device " + command.device + " is not connected");
  if (command.kind == json::CommandKind::calibrate && commands_.activeCalibration(target->link.get()))
    return fail("busy", "a calibration is already running on " + command.device);
  // Commands arrive parsed (parseMessage fills arguments for kind); one built otherwise must say what it is.
  if (json::kindOf(command.arguments) != command.kind)
    return fail("invalid_argument", "the command's arguments are not those of " + std::string(json::name(command.kind)));
  const std::optional<std::uint16_t> sequence = std::visit([&](const auto& message) { return target->link->send(message); },
                                                           encodeCommand(command.arguments));
  if (!sequence) return fail("busy", "device write queue full or command not encodable");
  const auto timeout = command.timeout_ms > 0 ? std::chrono::milliseconds(command.timeout_ms) : config_.command_timeout;
  commands_.add(PendingCommand{command.id, target->link.get(), command.device, command.kind, *sequence, false,
                               std::chrono::steady_clock::now() + timeout});
  logInfo("command " + command.id, std::string("sent ") + json::name(command.kind) + " to " + command.device);
}

void Gateway::sendStatus(const Device& device) {
  if (!uplink_ || device.serial.empty()) return;
  json::DeviceStatus status;
  status.device = device.serial;
  status.link = device.link->isUp() ? json::LinkState::up : json::LinkState::down;
  status.stats = linkStatsToJson(device.link->stats());
  status.t_ns = nowNs();
  uplink_->sendControl(json::serialize(status), false);
}

void Gateway::onUplinkConnected() {
  for (auto& device : devices_) {
    if (device.hello) uplink_->sendControl(json::serialize(*device.hello), false);
    sendStatus(device);
  }
}

void Gateway::onUplinkDisconnected(const std::string&) {}

asio::awaitable<void> Gateway::housekeeping() {
  auto next_status = std::chrono::steady_clock::now() + config_.status_interval;
  while (!stopped_) {
    ticker_.expires_after(std::chrono::milliseconds(10));
    co_await ticker_.async_wait(asio::as_tuple(asio::use_awaitable));
    if (stopped_) break;
    const auto now = std::chrono::steady_clock::now();
    for (auto& device : devices_) {
      if (device.buffer.size() > 0 && now - device.buffer.oldest >= kBatchInterval) flush(device);
    }
    for (const auto& outcome : commands_.expire(now)) commandResult(outcome);
    if (now >= next_status) {
      next_status = now + config_.status_interval;
      for (const auto& device : devices_) sendStatus(device);
    }
  }
}

}  // namespace rams::host
