// The gateway's GET /status (JSON) and /metrics (Prometheus text): what an operator reads about the uplink,
// the outbox, each device link and the commands, from the gateway loop's state (gateway.hpp).
#include <nlohmann/json.hpp>
#include <sstream>

#include "rams/host/gateway.hpp"
#include "rams/host/log.hpp"
#include "rams/host/translate.hpp"

namespace rams::host {

std::string Gateway::statusJson() const {
  nlohmann::json status;
  status["gateway_id"] = config_.uplink.gateway_id;
  status["utc_ns"] = nowNs();
  nlohmann::json uplink;
  // url: the server being tried or talked to; servers: the configured list, in failover order.
  uplink["url"] = uplink_ ? uplink_->currentServer() : "";
  uplink["servers"] = config_.uplink.servers;
  uplink["failovers"] = uplink_ ? uplink_->failovers() : 0;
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
                      {"disk_low", batcher_.diskLow()},
                      {"append_failing", batcher_.appendFailing()},
                      {"append_error", batcher_.appendError()}};
  status["devices"] = nlohmann::json::array();
  for (const auto& device : devices_) {
    const auto stats = linkStatsToJson(device.link->stats());
    status["devices"].push_back({{"path", device.link->path()},
                                 {"serial", device.serial},
                                 {"link", device.link->isUp() ? "up" : "down"},
                                 {"opens", device.link->reopenCount()},
                                 {"bytes", device.link->bytesReceived()},
                                 {"frames", stats.frames},
                                 {"crc_errors", stats.crc_errors},
                                 {"oversize", stats.oversize},
                                 {"unknown_type", stats.unknown_type},
                                 {"malformed", stats.malformed},
                                 {"dropped_bytes", stats.dropped_bytes},
                                 {"measurements", device.measurements},
                                 {"raw_imu_frames", device.raw_imu_frames},
                                 {"resets", device.resets},
                                 {"time_synchronised", device.time.synchronised()},
                                 // Measurements held until the time estimate settles after a (re)start.
                                 {"time_settled", device.time.settled()},
                                 // Started from the mapping the previous run stored (no step across a restart).
                                 {"time_continued", device.time.continued()},
                                 {"measurements_waiting", device.buffer.size()},
                                 {"clock_drift_ppm", device.time.drift() * 1e6},
                                 {"last_ack_seq", uplink_ ? uplink_->lastAckSeq(device.serial) : 0},
                                 {"last_frame_utc_ns", device.last_frame_utc_ns}});
  }
  status["commands_pending"] = commands_.pending();
  status["commands_received"] = commands_received_;
  status["commands_timed_out"] = commands_.timedOut();
  return status.dump();
}

std::string Gateway::metricsText() const {
  std::ostringstream out;
  auto metric = [&](const char* name, const char* type, const char* help) {
    out << "# HELP " << name << ' ' << help << "\n# TYPE " << name << ' ' << type << '\n';
  };
  metric("rams_gateway_uplink_connected", "gauge", "1 when the WebSocket link to the server is up");
  out << "rams_gateway_uplink_connected " << (uplink_ && uplink_->state() == UplinkState::connected ? 1 : 0) << '\n';
  metric("rams_gateway_uplink_server", "gauge", "1 for the configured server the uplink is trying or talking to, 0 for the others");
  for (const auto& url : config_.uplink.servers)
    out << "rams_gateway_uplink_server{url=\"" << url << "\"} " << (uplink_ && uplink_->currentServer() == url ? 1 : 0) << '\n';
  metric("rams_gateway_uplink_failovers_total", "counter", "times the uplink moved to the next server of its list");
  out << "rams_gateway_uplink_failovers_total " << (uplink_ ? uplink_->failovers() : 0) << '\n';
  metric("rams_gateway_outbox_measurements", "gauge", "measurements stored and not yet acknowledged");
  out << "rams_gateway_outbox_measurements " << outbox_.storedMeasurements() << '\n';
  metric("rams_gateway_outbox_bytes", "gauge", "payload bytes stored in the outbox");
  out << "rams_gateway_outbox_bytes " << outbox_.storedBytes() << '\n';
  metric("rams_gateway_outbox_dropped_measurements_total", "counter", "measurements dropped: outbox full, its disk full or below the reserve");
  out << "rams_gateway_outbox_dropped_measurements_total " << outbox_.droppedMeasurementsTotal() << '\n';
  metric("rams_gateway_outbox_disk_low", "gauge", "1 while free space is below --outbox_reserve_bytes (measurements dropped)");
  out << "rams_gateway_outbox_disk_low " << (batcher_.diskLow() ? 1 : 0) << '\n';
  metric("rams_gateway_outbox_append_failing", "gauge", "1 while outbox appends fail (disk full, I/O error; measurements dropped)");
  out << "rams_gateway_outbox_append_failing " << (batcher_.appendFailing() ? 1 : 0) << '\n';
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
