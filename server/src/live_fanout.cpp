#include "live_fanout.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "rams/proto/json/codec.hpp"

namespace rams::server {

LiveFanout::LiveFanout(net::io_context& io, const ServerConfig& config, Metrics& metrics)
    : config_(config), metrics_(metrics), live_tick_(io) {}

int64_t LiveFanout::intervalFor(double max_rate_hz) const {
  const double cap = config_.live_max_rate_hz;
  const double rate = max_rate_hz > 0 ? std::min(max_rate_hz, cap) : cap;
  return std::max<int64_t>(1, std::llround(1e9 / rate));
}

namespace {

// Appends the picked samples of in to out, keeping at most limit samples (the newest).
void appendBounded(pj::MeasurementColumns& out, const pj::MeasurementColumns& in, const std::vector<size_t>& picked,
                   size_t limit) {
  for (const size_t i : picked) {
    out.push(in.t_ns[i], in.angle_rad[i], in.sigma_rad[i], in.stationary[i] != 0, in.bias_radps[i], in.status[i]);
  }
  if (out.size() <= limit) return;
  const auto excess = static_cast<std::ptrdiff_t>(out.size() - limit);
  const auto trim = [excess](auto& column) { column.erase(column.begin(), column.begin() + excess); };
  trim(out.t_ns);
  trim(out.angle_rad);
  trim(out.sigma_rad);
  trim(out.stationary);
  trim(out.bias_radps);
  trim(out.status);
}

}  // namespace

void LiveFanout::Source::seen(size_t count, int64_t first_ns, int64_t last_ns) {
  // Sample period smoothed over batches (a late, bursty batch must not look like a faster device).
  double period_ns = 0;
  if (last_t_ns > 0 && last_ns > last_t_ns) {
    period_ns = static_cast<double>(last_ns - last_t_ns) / static_cast<double>(count);
  } else if (count >= 2 && last_ns > first_ns) {
    period_ns = static_cast<double>(last_ns - first_ns) / static_cast<double>(count - 1);
  }
  if (period_ns > 0) {
    const double smoothed = rate_hz > 0 ? 0.9 * 1e9 / rate_hz + 0.1 * period_ns : period_ns;
    rate_hz = 1e9 / smoothed;
  }
  last_t_ns = last_ns;
}

bool LiveFanout::wanted(const std::string& serial) const {
  for (const auto& [key, browser] : browsers_) {
    if (browser.wants(serial)) return true;
  }
  return false;
}

bool LiveFanout::publishSummary(const std::string& serial, const pj::BatchSummary& summary, bool whole_follows) {
  std::lock_guard lock(mutex_);
  const bool is_wanted = wanted(serial);
  if (is_wanted && whole_follows) return false;
  auto& device = sources_[serial];
  device.seen(summary.count, summary.first_t_ns, summary.last_t_ns);
  if (!is_wanted) device.last_interval.clear();  // as publishBatch does for intervals no browser uses
  return true;
}

pj::Interest LiveFanout::interest() {
  pj::Interest out;
  std::set<std::string_view> devices;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [key, browser] : browsers_) {
      if (browser.all) return {true, {}};
      devices.insert(browser.devices.begin(), browser.devices.end());
      if (devices.size() > pj::kMaxInterestNames) return {true, {}};
    }
    out.devices.assign(devices.begin(), devices.end());  // sorted and unique, as the set is
  }
  return out;
}

LiveFanout::InterestNotice::~InterestNotice() {
  if (fanout.interest_changed_) fanout.interest_changed_();
}

void LiveFanout::publishBatch(const pj::MeasurementBatch& batch) {
  const auto& in = batch.samples;
  if (in.size() == 0) return;
  std::lock_guard lock(mutex_);
  auto& device = sources_[batch.device];
  device.seen(in.size(), in.t_ns[0], in.t_ns[in.size() - 1]);
  const double source_rate_hz = device.rate_hz;
  // The live intervals of the browsers that want this device: each is decimated once, whatever the browser count.
  std::set<int64_t> intervals;
  for (const auto& [key, browser] : browsers_) {
    if (browser.wants(batch.device)) intervals.insert(browser.interval_ns);
  }
  std::vector<size_t> picked;
  for (const int64_t interval_ns : intervals) {
    // The latest sample of each interval that this batch reaches, so the browser sees the newest value at once;
    // an interval already served by an earlier batch is skipped. A clock that jumps back restarts the count.
    int64_t& sent = device.last_interval.try_emplace(interval_ns, std::numeric_limits<int64_t>::min()).first->second;
    const double out_rate = 1e9 / static_cast<double>(interval_ns);
    // A device no faster than this browser's rate gets every sample (time jitter would otherwise put two
    // samples in one interval now and then and drop one).
    const bool every_sample = source_rate_hz > 0 && source_rate_hz <= 1.25 * out_rate;
    const int64_t first_interval = in.t_ns[0] / interval_ns;
    if (sent != std::numeric_limits<int64_t>::min() && first_interval < sent - std::max<int64_t>(1, 1'000'000'000 / interval_ns)) {
      sent = std::numeric_limits<int64_t>::min();
    }
    picked.clear();
    for (size_t i = 0; i < in.size(); ++i) {
      const int64_t interval = in.t_ns[i] / interval_ns;
      if (!every_sample) {
        if (interval <= sent) continue;
        if (i + 1 < in.size() && in.t_ns[i + 1] / interval_ns == interval) continue;  // a later one is in this interval
      }
      picked.push_back(i);
      sent = interval;
    }
    if (picked.empty()) continue;
    auto& live = live_pending_[interval_ns][batch.device];
    live.device = batch.device;
    live.decimation = static_cast<uint32_t>(std::clamp(std::round(source_rate_hz / out_rate), 1.0, 1e6));
    appendBounded(live.samples, in, picked, pj::Limits{}.max_samples_per_batch);
  }
  // Forget intervals no browser uses any more (a browser may change its rate with every subscribe).
  std::erase_if(device.last_interval, [&](const auto& entry) { return intervals.count(entry.first) == 0; });
  if (!live_pending_.empty()) armLiveTick();
}

void LiveFanout::armLiveTick() {
  if (live_tick_armed_ || closed_) return;
  live_tick_armed_ = true;
  const auto tick = std::chrono::milliseconds(config_.live_tick_ms);
  live_tick_.expires_at(std::max(std::chrono::steady_clock::now(), last_live_tick_ + tick));
  live_tick_.async_wait([this](const boost::system::error_code& error) {
    if (!error) sendLive();
  });
}

void LiveFanout::sendLive() {
  // Entries per message: within the protocol's bounds (a message <= 1 MiB; one entry of 4096 samples is < 400 kB).
  const size_t max_entries = pj::Limits{}.max_live_batches;
  constexpr size_t kMaxMessageBytes = 512 * 1024;
  std::vector<std::pair<std::shared_ptr<const std::string>, std::vector<std::shared_ptr<WebSocketPeer>>>> out;
  {
    std::lock_guard lock(mutex_);
    live_tick_armed_ = false;
    last_live_tick_ = std::chrono::steady_clock::now();
    if (closed_) return;
    const auto pending = std::move(live_pending_);
    live_pending_.clear();
    // Each device's entry serialized once per live interval, shared by every browser of that interval.
    std::map<int64_t, std::vector<std::pair<const std::string*, std::string>>> entries;
    for (const auto& [interval_ns, devices] : pending) {
      auto& list = entries[interval_ns];
      for (const auto& [serial, live] : devices) {
        list.emplace_back(&serial, std::string());
        pj::serializeTo(list.back().second, live);
      }
    }
    // Browsers that want the same entries share the messages (all of them, when every page subscribes to "*").
    std::map<std::vector<const std::string*>, std::vector<std::shared_ptr<WebSocketPeer>>> audiences;
    std::vector<const std::string*> wanted;
    for (const auto& [key, browser] : browsers_) {
      const auto list = entries.find(browser.interval_ns);
      if (list == entries.end()) continue;
      wanted.clear();
      for (const auto& [serial, text] : list->second) {
        if (browser.wants(*serial)) wanted.push_back(&text);
      }
      if (wanted.empty()) continue;
      if (auto peer = browser.peer.lock()) audiences[wanted].push_back(std::move(peer));
    }
    for (auto& [texts, peers] : audiences) {
      for (size_t first = 0; first < texts.size();) {
        size_t end = first, bytes = 0;
        while (end < texts.size() && end - first < max_entries && (end == first || bytes + texts[end]->size() <= kMaxMessageBytes)) {
          bytes += texts[end++]->size();
        }
        std::string message;
        message.reserve(bytes + 64);
        pj::serializeLiveTo(message, {texts.begin() + static_cast<std::ptrdiff_t>(first), texts.begin() + static_cast<std::ptrdiff_t>(end)});
        out.emplace_back(std::make_shared<const std::string>(std::move(message)), peers);
        first = end;
      }
    }
  }
  for (const auto& [text, peers] : out) {
    for (const auto& peer : peers) peer->send(text, true);
  }
}

void LiveFanout::addBrowser(const std::shared_ptr<WebSocketPeer>& peer) {
  std::lock_guard lock(mutex_);
  auto& browser = browsers_[peer.get()];
  browser.peer = peer;
  browser.interval_ns = intervalFor(0);
}

void LiveFanout::removeBrowser(const WebSocketPeer* peer) {
  const InterestNotice notice{*this};
  std::lock_guard lock(mutex_);
  const auto it = browsers_.find(peer);
  if (it == browsers_.end()) return;
  subscribed_names_ -= it->second.devices.size();
  browsers_.erase(it);
}

size_t LiveFanout::subscribedNames() {
  std::lock_guard lock(mutex_);
  return subscribed_names_;
}

LiveFanout::Subscribed LiveFanout::subscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices,
                                             double max_rate_hz) {
  const InterestNotice notice{*this};
  std::lock_guard lock(mutex_);
  const auto it = browsers_.find(peer);
  if (it == browsers_.end()) return {};
  // Names are counted before anything is applied, so that a refused subscribe costs no memory at all.
  std::set<std::string_view> fresh;
  for (const auto& device : devices) {
    if (device != "*" && !it->second.devices.contains(device)) fresh.insert(device);
  }
  const size_t per_socket = config_.max_subscriptions;
  const size_t total = config_.max_subscribed_names;
  if (it->second.devices.size() + fresh.size() > per_socket) {
    ++metrics_.subscribe_refused;
    return {"subscribe refused: this connection would hold " + std::to_string(it->second.devices.size() + fresh.size()) +
                " device names, over --max-subscriptions " + std::to_string(per_socket) + " (\"*\" counts as one)",
            nullptr};
  }
  if (subscribed_names_ + fresh.size() > total) {
    ++metrics_.subscribe_refused;
    return {"subscribe refused: the server holds " + std::to_string(subscribed_names_) +
                " subscribed names of --max-subscribed-names " + std::to_string(total) + "; try again later",
            nullptr};
  }
  subscribed_names_ += fresh.size();
  it->second.interval_ns = intervalFor(max_rate_hz);  // the latest subscribe sets the connection's rate
  for (const auto& device : devices) {
    if (device == "*") {
      it->second.all = true;
    } else {
      it->second.devices.insert(device);
    }
  }
  return {"", it->second.peer.lock()};
}

void LiveFanout::unsubscribe(const WebSocketPeer* peer, const std::vector<std::string>& devices) {
  const InterestNotice notice{*this};
  std::lock_guard lock(mutex_);
  const auto it = browsers_.find(peer);
  if (it == browsers_.end()) return;
  for (const auto& device : devices) {
    if (device == "*") {
      it->second.all = false;
      subscribed_names_ -= it->second.devices.size();
      it->second.devices.clear();
    } else {
      subscribed_names_ -= it->second.devices.erase(device);
    }
  }
}

void LiveFanout::publish(const std::string& serial, const pj::Message& message, bool droppable) {
  std::vector<std::shared_ptr<WebSocketPeer>> targets;
  {
    std::lock_guard lock(mutex_);
    for (const auto& [key, browser] : browsers_) {
      if (browser.wants(serial)) {
        if (auto peer = browser.peer.lock()) targets.push_back(std::move(peer));
      }
    }
  }
  if (targets.empty()) return;
  auto text = std::make_shared<const std::string>(pj::serialize(message));
  for (const auto& peer : targets) peer->send(text, droppable);
}

void LiveFanout::closeAll() {
  std::vector<std::shared_ptr<WebSocketPeer>> peers;
  {
    std::lock_guard lock(mutex_);
    for (auto& [key, browser] : browsers_) {
      if (auto peer = browser.peer.lock()) peers.push_back(peer);
    }
    closed_ = true;
    live_tick_.cancel();
    live_pending_.clear();
  }
  for (const auto& peer : peers) peer->closeGoingAway();
}

}  // namespace rams::server
