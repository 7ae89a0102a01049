// The browsers' side of /ws/live: who subscribed to which devices at what rate, the decimation of each accepted
// batch to those rates, and the live tick that packs the gathered samples into as few messages as the protocol's
// bounds allow. Knows nothing of gateways or the store.
#pragma once
#include <boost/asio.hpp>

#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include "context.hpp"
#include "rams/proto/json/batch_summary.hpp"
#include "rams/proto/json/interest.hpp"
#include "rams/proto/json/messages.hpp"
#include "sessions.hpp"

namespace rams::server {

namespace pj = rams::proto::json;

class LiveFanout {
 public:
  LiveFanout(net::io_context& io, const ServerConfig& config, Metrics& metrics);

  void addBrowser(const std::shared_ptr<WebSocketPeer>& peer);
  void removeBrowser(const WebSocketPeer* peer);

  struct Subscribed {
    std::string refused;                   // why the subscribe was refused as a whole; "" when applied
    std::shared_ptr<WebSocketPeer> peer;   // the browser, to send it the current status (null: not a browser)
  };
  // max_rate_hz: live samples per second per device this browser wants (0 = --live-max-rate, which also caps it).
  // Refused as a whole when --max-subscriptions per socket or --max-subscribed-names in total would be exceeded.
  Subscribed subscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices, double max_rate_hz = 0);
  void unsubscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices);
  size_t subscribedNames();

  // Sends to every browser subscribed to the device.
  void publish(const std::string& serial, const pj::Message& message, bool droppable);
  // Decimates the batch for every live rate its browsers use; the samples go out at the next live tick.
  void publishBatch(const pj::MeasurementBatch& batch);
  // A batch known only by its summary (another instance's, cluster_link.hpp): when no browser wants the device,
  // does what publishBatch does then (the device's live rate estimate) and returns true; else does nothing and
  // returns false, and the caller publishes the batch itself. whole_follows false (the sender published the
  // summary alone: it did not know yet that a browser here wants the device): the live rate estimate is kept
  // whether wanted or not, and true returned.
  bool publishSummary(const std::string& serial, const pj::BatchSummary& summary, bool whole_follows = true);

  // The devices this instance's browsers watch, over all of them ("*" past pj::kMaxInterestNames names).
  pj::Interest interest();
  // Called, outside the lock, after every subscribe, unsubscribe and browser removal (the interest may have
  // changed). One listener (ClusterLink); set before the first browser connects.
  void onInterestChange(std::function<void()> listener) { interest_changed_ = std::move(listener); }

  // Closes every browser and stops the live tick.
  void closeAll();

 private:
  struct Browser {
    std::weak_ptr<WebSocketPeer> peer;
    bool all = false;
    std::set<std::string> devices;
    int64_t interval_ns = 0;  // one live sample per device per interval; set at subscribe
    bool wants(const std::string& serial) const { return all || devices.count(serial) > 0; }
  };
  struct Source {
    int64_t last_t_ns = 0;
    double rate_hz = 0;  // measured from successive batches
    // Per live interval length (ns): index of the last interval a sample was sent for (t_ns / interval).
    std::map<int64_t, int64_t> last_interval;
    void seen(size_t count, int64_t first_ns, int64_t last_ns);  // a batch's span: rate_hz and last_t_ns
  };

  int64_t intervalFor(double max_rate_hz) const;
  bool wanted(const std::string& serial) const;  // a browser is subscribed to it or to "*"; mutex_ held
  void armLiveTick();  // mutex_ held
  void sendLive();     // the live tick: one live message per browser with the samples gathered since the last

  // Declared before the lock of a change to the subscriptions: tells the listener once the lock is released.
  struct InterestNotice {
    const LiveFanout& fanout;
    ~InterestNotice();
  };

  const ServerConfig& config_;
  Metrics& metrics_;
  std::function<void()> interest_changed_;
  std::mutex mutex_;
  std::map<const WebSocketPeer*, Browser> browsers_;
  std::map<std::string, Source> sources_;
  size_t subscribed_names_ = 0;  // sum of every browser's devices.size(), bounded by --max-subscribed-names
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
