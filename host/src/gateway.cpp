#include "rams/host/gateway.hpp"

#include <boost/asio/as_tuple.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/detached.hpp>
#include <boost/asio/use_awaitable.hpp>
#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>
#include <sys/statvfs.h>

#include <filesystem>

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
      ticker_(io) {
  for (const auto& path : config_.devices) {
    auto& device = devices_.emplace_back();
    DeviceLinkOptions options;
    options.path = path;
    options.baud = config_.baud;
    options.retry_min = config_.device_retry_min;
    options.retry_max = config_.device_retry_max;
    options.connect_timeout = config_.connect_timeout;
    device.link = std::make_unique<DeviceLink>(io_, options, *this);
  }
  if (!config_.server_url.empty()) {
    UplinkOptions options;
    options.url = config_.server_url;
    options.gateway_id = config_.gateway_id;
    options.token = config_.token;
    options.ca_file = config_.ca_file;
    options.insecure = config_.insecure;
    options.inflight_batches = config_.inflight_batches;
    options.connect_timeout = config_.connect_timeout;
    options.handshake_timeout = config_.handshake_timeout;
    options.write_timeout = config_.write_timeout;
    options.idle_timeout = config_.idle_timeout;
    options.ack_timeout = config_.ack_timeout;
    options.reconnect_min = config_.reconnect_min;
    options.reconnect_max = config_.reconnect_max;
    uplink_.emplace(io_, options, outbox_, *this);
  }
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
  for (const auto& command : commands_) {
    commandResult(command.id, command.device->serial, json::CommandState::failed, "gateway_stopping",
                  "the gateway shut down before the device answered");
  }
  commands_.clear();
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
  for (auto it = commands_.begin(); it != commands_.end();) {
    if (it->device == &device) {
      commandResult(it->id, device.serial, json::CommandState::failed, "device_disconnected",
                    "device link went down before the device answered: " + reason);
      it = commands_.erase(it);
    } else {
      ++it;
    }
  }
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
      json::CalibrationProgress out;
      out.device = device.serial;
      if (auto* calibration = activeCalibration(device)) out.command_id = calibration->id;
      out.positions_captured = progress.positions_captured;
      out.positions_needed = std::max<std::uint32_t>(1, progress.positions_needed);
      out.stationary = (progress.flags & proto::progress_flags::stationary) != 0;
      out.active = (progress.flags & proto::progress_flags::active) != 0;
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
  auto* calibration = activeCalibration(device);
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
    commandResult(calibration->id, device.serial, json::CommandState::done, out.accepted ? "ok" : out.reason,
                  out.accepted ? done_text : proto::describe(result.reason));
    commands_.remove_if([&](const PendingCommand& command) { return &command == calibration; });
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
    if (device.dropped_before_hello > 0) {
      durableEvent(device, json::EventKind::measurements_dropped, "before_hello", device.dropped_before_hello,
                   std::to_string(device.dropped_before_hello) +
                       " measurements arrived before the device said who it is and did not fit the buffer");
      device.dropped_before_hello = 0;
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
  if (device.pending.size() == 0) device.oldest_pending = std::chrono::steady_clock::now();
  for (std::size_t i = 0; i < measurement.count; ++i) {
    const auto& sample = measurement.samples[i];
    if (device.serial.empty() && device.pending.size() >= kMaxSamplesBeforeHello) {
      ++device.dropped_before_hello;
      continue;
    }
    device.pending_device_us.push_back(base + sample.time_offset_us);
    device.pending.push(0, sample.angle_rad, std::max(0.0f, sample.sigma_rad),
                        (sample.flags & proto::kMeasurementStationary) != 0, sample.bias_radps, sample.status);
    ++device.measurements;
  }
  if (!device.serial.empty() && device.pending.size() >= config_.max_batch_measurements) {
    // Held while the time estimate settles, but never more than the before-hello bound.
    flush(device, device.pending.size() >= kMaxSamplesBeforeHello);
  }
}

void Gateway::onChunkDecoded(DeviceLink&) {}

void Gateway::flush(Device& device, bool force) {
  if (device.serial.empty() || device.pending.size() == 0) return;
  if (!force && !device.time.settled() && std::chrono::steady_clock::now() - device.oldest_pending < kMaxTimeHold) return;
  for (std::size_t i = 0; i < device.pending.size(); ++i) {
    device.pending.t_ns[i] = device.time.toUtcNs(device.pending_device_us[i]);
  }
  const DeviceClock clock{static_cast<double>(device.pending_device_us.back()), device.time.appliedOffsetNs()};
  const std::size_t total = device.pending.size();
  std::size_t start = 0;
  while (start < total) {
    const std::size_t count = std::min(config_.max_batch_measurements, total - start);
    json::MeasurementBatch batch;
    batch.device = device.serial;
    auto& columns = batch.samples;
    const auto& pending = device.pending;
    auto slice = [&](const auto& column) {
      using Column = std::decay_t<decltype(column)>;
      return Column(column.begin() + static_cast<std::ptrdiff_t>(start),
                    column.begin() + static_cast<std::ptrdiff_t>(start + count));
    };
    columns.t_ns = slice(pending.t_ns);
    columns.angle_rad = slice(pending.angle_rad);
    columns.sigma_rad = slice(pending.sigma_rad);
    columns.stationary = slice(pending.stationary);
    columns.bias_radps = slice(pending.bias_radps);
    columns.status = slice(pending.status);
    if (belowReserve()) {
      appendFailed(device, count, "free space on the outbox's file system is below the reserve of " +
                                      std::to_string(config_.outbox_reserve_bytes) + " bytes");
      start += count;
      continue;
    }
    try {
      outbox_.append(device.serial, static_cast<std::uint32_t>(count), [&](std::uint64_t seq) {
        batch.seq = seq;
        std::string payload;
        json::serializeTo(payload, batch);
        return payload;
      }, start + count == total ? &clock : nullptr);
      appendWorked();
    } catch (const std::exception& error) {
      // Disk full or I/O error: the samples are lost, and counted like those of a full outbox.
      appendFailed(device, count, error.what());
    }
    start += count;
  }
  device.pending.clear();
  device.pending_device_us.clear();
  if (uplink_) uplink_->notify();
}

namespace {
constexpr auto kLossSummaryInterval = std::chrono::seconds(10);
}  // namespace

bool Gateway::belowReserve() {
  const auto now = std::chrono::steady_clock::now();
  if (config_.outbox_reserve_bytes == 0) return false;
  if (now - free_checked_ >= std::chrono::milliseconds(500)) {
    free_checked_ = now;
    auto directory = std::filesystem::path(config_.outbox_path).parent_path();
    if (directory.empty()) directory = ".";
    struct statvfs fs {};
    below_reserve_ = statvfs(directory.c_str(), &fs) == 0 &&
                     static_cast<std::uint64_t>(fs.f_bavail) * fs.f_frsize < config_.outbox_reserve_bytes;
  }
  disk_low_ = below_reserve_;
  return below_reserve_;
}

void Gateway::appendFailed(const Device& device, std::size_t count, const std::string& reason) {
  outbox_.countLost(device.serial, count);
  lost_while_failing_ += count;
  const auto now = std::chrono::steady_clock::now();
  if (append_failure_.empty()) {
    append_failure_ = reason;
    last_loss_summary_ = now;
    logError(kLog, "outbox append failed (" + reason + "): new measurements are dropped and counted in "
                   "dropped_measurements, and reported to the server, until appends work again");
  } else if (now - last_loss_summary_ >= kLossSummaryInterval) {
    last_loss_summary_ = now;
    logError(kLog, "outbox appends still failing (" + reason + "): " + std::to_string(lost_while_failing_) +
                       " measurements dropped so far");
  }
}

void Gateway::appendWorked() {
  if (append_failure_.empty()) return;
  logInfo(kLog, "outbox appends work again; " + std::to_string(lost_while_failing_) +
                    " measurements were dropped while they failed (" + append_failure_ + ")");
  append_failure_.clear();
  lost_while_failing_ = 0;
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

void Gateway::commandResult(const std::string& id, const std::string& device, json::CommandState state,
                            std::string code, std::string message) {
  logInfo("command " + id, std::string(json::name(state)) + " " + code + (message.empty() ? "" : ": " + message));
  if (!uplink_) return;
  json::CommandResult result;
  result.id = id;
  result.device = device;
  result.state = state;
  result.code = std::move(code);
  result.message = std::move(message);
  uplink_->sendControl(json::serialize(result), true);
}

Gateway::PendingCommand* Gateway::activeCalibration(Device& device) {
  for (auto& command : commands_) {
    if (command.device == &device && command.kind == json::CommandKind::calibrate) return &command;
  }
  return nullptr;
}

void Gateway::handleCommandAnswer(Device& device, std::uint16_t sequence, bool ok, std::uint8_t result) {
  for (auto it = commands_.begin(); it != commands_.end(); ++it) {
    if (it->device != &device || it->sequence != sequence || it->acknowledged) continue;
    if (!ok) {
      commandResult(it->id, device.serial, json::CommandState::failed, proto::resultName(result),
                    proto::describe(static_cast<proto::ResultCode>(result)));
      commands_.erase(it);
    } else if (it->kind == json::CommandKind::calibrate) {
      it->acknowledged = true;
      it->deadline = std::chrono::steady_clock::now() + kCalibrationResultTimeout;
      commandResult(it->id, device.serial, json::CommandState::acknowledged, "ok", "calibration started");
    } else {
      commandResult(it->id, device.serial, json::CommandState::done, "ok", "");
      // Axis, zero and configuration live in the hello: ask for a fresh one so the server's view follows.
      if (it->kind == json::CommandKind::set_axis || it->kind == json::CommandKind::zero ||
          it->kind == json::CommandKind::set_config || it->kind == json::CommandKind::accept_calibration ||
          it->kind == json::CommandKind::discard_calibration)
        device.link->send(proto::GetInfo{});
      commands_.erase(it);
    }
    return;
  }
}

void Gateway::onCommand(const json::Command& command) {
  ++commands_received_;
  Device* target = nullptr;
  for (auto& device : devices_) {
    if (device.serial == command.device) target = &device;
  }
  auto fail = [&](const char* code, const std::string& message) {
    commandResult(command.id, command.device, json::CommandState::failed, code, message);
  };
  if (!target) return fail("unknown_device", "no device " + command.device + " on this gateway");
  if (!target->link->isUp()) return fail("device_offline", "device " + command.device + " is not connected");
  if (command.kind == json::CommandKind::calibrate && activeCalibration(*target))
    return fail("busy", "a calibration is already running on " + command.device);
  // Commands arrive parsed (parseMessage fills arguments for kind); one built otherwise must say what it is.
  if (json::kindOf(command.arguments) != command.kind)
    return fail("invalid_argument", "the command's arguments are not those of " + std::string(json::name(command.kind)));
  const std::optional<std::uint16_t> sequence = std::visit([&](const auto& message) { return target->link->send(message); },
                                                           encodeCommand(command.arguments));
  if (!sequence) return fail("busy", "device write queue full or command not encodable");
  const auto timeout = command.timeout_ms > 0 ? std::chrono::milliseconds(command.timeout_ms) : config_.command_timeout;
  commands_.push_back(PendingCommand{command.id, target, command.kind, *sequence, false,
                                     std::chrono::steady_clock::now() + timeout});
  logInfo("command " + command.id, std::string("sent ") + json::name(command.kind) + " to " + command.device);
}

void Gateway::sendStatus(const Device& device) {
  if (!uplink_ || device.serial.empty()) return;
  json::DeviceStatus status;
  status.device = device.serial;
  status.link = device.link->isUp() ? json::LinkState::up : json::LinkState::down;
  const auto& stats = device.link->stats();
  status.stats.frames = stats.frames;
  status.stats.crc_errors = stats.crc_errors;
  status.stats.oversize = stats.oversize;
  status.stats.unknown_type = stats.unknown_type;
  status.stats.malformed = stats.malformed + stats.bad_version + stats.cobs_errors + stats.runts;
  status.stats.dropped_bytes = stats.dropped_bytes;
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
      if (device.pending.size() > 0 && now - device.oldest_pending >= kBatchInterval) flush(device);
    }
    for (auto it = commands_.begin(); it != commands_.end();) {
      if (now < it->deadline) {
        ++it;
        continue;
      }
      ++commands_timed_out_;
      commandResult(it->id, it->device->serial, json::CommandState::timed_out, "no_response",
                    it->acknowledged ? "no calibration result in time" : "the device did not answer in time");
      it = commands_.erase(it);
    }
    if (now >= next_status) {
      next_status = now + config_.status_interval;
      for (const auto& device : devices_) sendStatus(device);
    }
  }
}

std::string Gateway::statusJson() const {
  nlohmann::json status;
  status["gateway_id"] = config_.gateway_id;
  status["utc_ns"] = nowNs();
  nlohmann::json uplink;
  uplink["url"] = config_.server_url;
  if (uplink_) {
    uplink["state"] = name(uplink_->state());
    uplink["connects"] = uplink_->connects();
    uplink["batches_sent"] = uplink_->batchesSent();
    uplink["last_ack_utc_ns"] = uplink_->lastAckUtcNs();
    uplink["last_error"] = uplink_->lastError();
    uplink["control_messages_dropped"] = uplink_->controlDropped();
  } else {
    uplink["state"] = "off";
  }
  status["uplink"] = uplink;
  status["outbox"] = {{"path", config_.outbox_path},
                      {"batches", outbox_.storedBatches()},
                      {"measurements", outbox_.storedMeasurements()},
                      {"events", outbox_.storedEvents()},
                      {"bytes", outbox_.storedBytes()},
                      {"max_bytes", config_.outbox_max_bytes},
                      {"dropped_measurements", outbox_.droppedMeasurementsTotal()},
                      {"reserve_bytes", config_.outbox_reserve_bytes},
                      {"disk_low", disk_low_},
                      {"append_failing", !append_failure_.empty()},
                      {"append_error", append_failure_}};
  status["devices"] = nlohmann::json::array();
  for (const auto& device : devices_) {
    const auto& stats = device.link->stats();
    status["devices"].push_back({{"path", device.link->path()},
                                 {"serial", device.serial},
                                 {"link", device.link->isUp() ? "up" : "down"},
                                 {"opens", device.link->reopenCount()},
                                 {"bytes", device.link->bytesReceived()},
                                 {"frames", stats.frames},
                                 {"crc_errors", stats.crc_errors},
                                 {"oversize", stats.oversize},
                                 {"unknown_type", stats.unknown_type},
                                 {"malformed", stats.malformed + stats.bad_version + stats.cobs_errors + stats.runts},
                                 {"dropped_bytes", stats.dropped_bytes},
                                 {"measurements", device.measurements},
                                 {"raw_imu_frames", device.raw_imu_frames},
                                 {"resets", device.resets},
                                 {"time_synchronised", device.time.synchronised()},
                                 // Measurements held until the time estimate settles after a (re)start.
                                 {"time_settled", device.time.settled()},
                                 // Started from the mapping the previous run stored (no step across a restart).
                                 {"time_continued", device.time.continued()},
                                 {"measurements_waiting", device.pending.size()},
                                 {"clock_drift_ppm", device.time.drift() * 1e6},
                                 {"last_ack_seq", uplink_ ? uplink_->lastAckSeq(device.serial) : 0},
                                 {"last_frame_utc_ns", device.last_frame_utc_ns}});
  }
  status["commands_pending"] = commands_.size();
  status["commands_received"] = commands_received_;
  status["commands_timed_out"] = commands_timed_out_;
  return status.dump();
}

std::string Gateway::metricsText() const {
  std::ostringstream out;
  auto metric = [&](const char* name, const char* type, const char* help) {
    out << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
  };
  metric("rams_gateway_uplink_connected", "gauge", "1 when the WebSocket link to the server is up");
  out << "rams_gateway_uplink_connected " << (uplink_ && uplink_->state() == UplinkState::connected ? 1 : 0) << '\n';
  metric("rams_gateway_outbox_measurements", "gauge", "measurements stored and not yet acknowledged");
  out << "rams_gateway_outbox_measurements " << outbox_.storedMeasurements() << '\n';
  metric("rams_gateway_outbox_bytes", "gauge", "payload bytes stored in the outbox");
  out << "rams_gateway_outbox_bytes " << outbox_.storedBytes() << '\n';
  metric("rams_gateway_outbox_dropped_measurements_total", "counter", "measurements dropped: outbox full, its disk full or below the reserve");
  out << "rams_gateway_outbox_dropped_measurements_total " << outbox_.droppedMeasurementsTotal() << '\n';
  metric("rams_gateway_outbox_disk_low", "gauge", "1 while free space is below --outbox_reserve_bytes (measurements dropped)");
  out << "rams_gateway_outbox_disk_low " << (disk_low_ ? 1 : 0) << '\n';
  metric("rams_gateway_outbox_append_failing", "gauge", "1 while outbox appends fail (disk full, I/O error; measurements dropped)");
  out << "rams_gateway_outbox_append_failing " << (append_failure_.empty() ? 0 : 1) << '\n';
  metric("rams_gateway_last_ack_utc_seconds", "gauge", "time of the last acknowledgement from the server");
  out << "rams_gateway_last_ack_utc_seconds " << (uplink_ ? uplink_->lastAckUtcNs() / 1e9 : 0) << '\n';
  metric("rams_gateway_device_link_up", "gauge", "1 when the device link is open");
  for (const auto& device : devices_)
    out << "rams_gateway_device_link_up{path=\"" << device.link->path() << "\"} " << (device.link->isUp() ? 1 : 0) << '\n';
  metric("rams_gateway_device_frames_total", "counter", "valid frames decoded");
  for (const auto& device : devices_)
    out << "rams_gateway_device_frames_total{path=\"" << device.link->path() << "\"} " << device.link->stats().frames << '\n';
  metric("rams_gateway_device_crc_errors_total", "counter", "frames dropped for a bad CRC");
  for (const auto& device : devices_)
    out << "rams_gateway_device_crc_errors_total{path=\"" << device.link->path() << "\"} " << device.link->stats().crc_errors << '\n';
  metric("rams_gateway_device_measurements_total", "counter", "measurements received");
  for (const auto& device : devices_)
    out << "rams_gateway_device_measurements_total{path=\"" << device.link->path() << "\"} " << device.measurements << '\n';
  return out.str();
}

}  // namespace rams::host
