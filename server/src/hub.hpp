// Who is connected and what flows between them: which gateway holds which device, the exactly-once sequence
// bookkeeping of ingest, browser subscriptions and live fan-out, and the life cycle of commands.
#pragma once
#include <boost/asio.hpp>

#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>

#include "context.hpp"
#include "rams/proto/json/messages.hpp"
#include "sessions.hpp"

namespace rams::server {

namespace pj = rams::proto::json;

class Hub {
 public:
  explicit Hub(Context& context);

  // ---- gateways and devices ----
  void gatewayConnected(const std::string& gateway_id, const std::shared_ptr<WebSocketPeer>& peer);
  void gatewayDisconnected(const std::string& gateway_id, const WebSocketPeer* peer);
  void deviceOnGateway(const std::string& serial, const std::string& gateway_id);
  // A gateway speaks for a device it owns: the first gateway to announce a device owns it, until an admin
  // releases it (releaseDevice; PATCH /api/v1/devices/{serial} {"gateway_id": ""}). Returns the owner when the
  // claim is refused, "" when granted.
  std::string claimDevice(const std::string& serial, const std::string& gateway_id);
  void releaseDevice(const std::string& serial);
  // Updates the live status of a device and pushes a device_update to its subscribers.
  void deviceHello(const pj::DeviceHello& hello, const std::string& gateway_id);
  // Returns true when the reported link state changed (down after up, up after down, or the first report is
  // down): one link event per unplug and per replug, however often the gateway repeats its status.
  bool deviceStatus(const pj::DeviceStatus& status, const std::string& gateway_id);
  void deviceRenamed(const std::string& serial, const std::string& name);
  // An accepted calibration: the device now measures about this axis.
  void deviceCalibrated(const std::string& serial, const std::array<double, 3>& axis);
  nlohmann::json liveStatus(const std::string& serial);
  std::vector<pj::CommittedSeq> committedFor(const std::string& gateway_id);

  // ---- ingest (exactly once) ----
  // accept: the next seq after every one reserved; already_committed: ack it again; in_flight: its commit is under
  // way; gap: a seq before it is missing (refused, the ack stays); too_far: more than max_seq_ahead past the last
  // committed, which no honest gateway sends (refused).
  enum class Admission { accept, already_committed, in_flight, gap, too_far };
  // Decides what to do with a batch; "accept" reserves its sequence number until committed() or failed(), in the
  // device's current epoch (a failure starts a new one).
  Admission admit(const std::string& serial, uint64_t seq, uint64_t& committed_seq, uint64_t& epoch);
  // The store committed the batch: acks the device's committed seq to the gateway now holding the device.
  void committed(const std::string& serial, uint64_t seq);
  // The batch was not committed (storage failure, or it followed one that failed): every reservation after the
  // committed seq is released, so that the gateway's resends are accepted in order, and the gateway is told.
  // A failure from an older epoch is one of those released reservations and changes nothing.
  void failed(const std::string& serial, uint64_t seq, uint64_t epoch, const std::string& reason);
  // Decimates the batch for every live rate its browsers use; the samples go out at the next live tick.
  void publishBatch(const pj::MeasurementBatch& batch);

  // ---- browsers ----
  void addBrowser(const std::shared_ptr<WebSocketPeer>& peer);
  void removeBrowser(const WebSocketPeer* peer);
  // max_rate_hz: live samples per second per device this browser wants (0 = --live-max-rate, which also caps it).
  // Returns why a subscribe was refused as a whole (--max-subscriptions per socket or --max-subscribed-names in
  // total would be exceeded), or "" when applied.
  std::string subscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices, double max_rate_hz = 0);
  size_t subscribedNames();
  void unsubscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices);
  // Sends to every browser subscribed to the device.
  void publish(const std::string& serial, const pj::Message& message, bool droppable);

  // ---- commands ----
  // Sends a stored (pending) command to the gateway holding the device and tracks it to a final state.
  void dispatch(int64_t id, const std::string& serial, pj::CommandKind kind, const nlohmann::json& args,
                uint32_t timeout_ms, const std::string& requested_by);
  // Only from the gateway the command was sent to; false (nothing changes) from any other.
  bool commandResult(const pj::CommandResult& result, const std::string& gateway_id);

  void closeAll();  // also stops the live tick


 private:
  struct SequenceState {
    uint64_t accepted = 0;   // highest seq reserved: committed, or on its way to the writer (all before it too)
    uint64_t committed = 0;  // every seq up to this one is stored
    uint64_t epoch = 0;      // +1 at each failure: reservations made before it are void
  };
  struct LiveDevice {
    pj::DeviceUpdate update;
    pj::LinkStats stats;
    double last_angle_rad = 0;
    int64_t last_t_ns = 0;
    bool stationary = false;
    double source_rate_hz = 0;  // measured from successive batches
    std::optional<pj::LinkState> reported_link;  // as the gateway last reported it (not our view of the gateway)
    // Per live interval length (ns): index of the last interval a sample was sent for (t_ns / interval).
    std::map<int64_t, int64_t> last_interval;
  };
  struct Browser {
    std::weak_ptr<WebSocketPeer> peer;
    bool all = false;
    std::set<std::string> devices;
    int64_t interval_ns = 0;  // one live sample per device per interval; set at subscribe
  };
  struct Pending {
    std::string serial;
    std::string gateway_id;  // the gateway it was sent to: the only one whose command_result counts
    pj::CommandKind kind;
    pj::CommandPhase phase;
    std::string requested_by;
    std::shared_ptr<net::steady_timer> timer;
  };

  void setPhase(int64_t id, pj::CommandPhase phase, const std::string& code, const std::string& message);
  void sendTo(const std::string& gateway_id, const pj::Message& message);
  LiveDevice& liveDevice(const std::string& serial);  // mutex_ held
  void pushDeviceUpdate(const std::string& serial);    // mutex_ must NOT be held
  int64_t intervalFor(double max_rate_hz) const;
  void armLiveTick();  // mutex_ held
  void sendLive();     // the live tick: one live message per browser with the samples gathered since the last


  Context& context_;
  std::mutex mutex_;
  std::map<std::string, std::weak_ptr<WebSocketPeer>> gateways_;
  std::map<std::string, std::string> device_gateway_;
  std::map<std::string, std::string> device_owner_;  // serial -> owning gateway id (devices.gateway_id at start)
  std::map<std::string, SequenceState> sequences_;
  std::map<std::string, LiveDevice> devices_;
  std::map<const WebSocketPeer*, Browser> browsers_;
  size_t subscribed_names_ = 0;  // sum of every browser's devices.size(), bounded by --max-subscribed-names
  std::map<int64_t, Pending> commands_;
  // Live samples not sent yet, per live interval (ns) and device: at most max_samples_per_batch per device, the
  // oldest dropped first, so memory stays bounded whatever a gateway sends between two ticks.
  std::map<int64_t, std::map<std::string, pj::LiveBatch>> live_pending_;
  // Armed only while samples wait (an idle server does not wake up); a tick follows the previous one by at least
  // live_tick_ms, so a browser gets at most one live message per tick whatever the number of devices.
  net::steady_timer live_tick_;
  bool live_tick_armed_ = false;
  bool closed_ = false;
  std::chrono::steady_clock::time_point last_live_tick_{};
};

}  // namespace rams::server
