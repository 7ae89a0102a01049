// Fixed-lag rollback of the stationary updates at a motion onset.
// A stationarity detector sees a slow onset late (a minimum-jerk move from rest reaches the detector's rate
// threshold only after a few hundred ms): until then the zero-rate update takes the real rate for gyro bias and
// the accelerometer update takes the lever arm's tangential term θ̈ (v × r) for a change of angle. Both
// corrupt the filter before the move (see bench/README.md, scenario onset-sweep). While stationary the
// filter is snapshotted every `interval` seconds (after its prediction, before the sample's updates); when the
// detector ends the stop, the filter goes back to the newest snapshot at least `lag` seconds old (or the stop's
// first) and integrates the gyro since then in one prediction step: every update of the last `lag` seconds of
// the stop is undone, the rate integral is kept. No heap: a fixed ring.
#pragma once

#include <array>
#include <cmath>

#include "rams/core/angle_ekf.hpp"

namespace rams::core {

template <class S> class OnsetRollback {
 public:
  static constexpr int capacity = 24;  // ring of snapshots: capacity * interval must exceed lag

  // A stop begins; `ekf` is the filter after this sample's prediction, before its updates.
  void begin(const AngleEkf<S>& ekf, S t) {
    count_ = 0;
    head_ = 0;
    rate_integral_.setZero();
    elapsed_ = S(0);
    take(ekf, t);
  }
  // Once per stationary sample after begin(), after the prediction with `rate` over `step`, before updates.
  void add(const AngleEkf<S>& ekf, const Vector3<S>& rate, S step, S t, S interval) {
    rate_integral_ += rate * step;
    elapsed_ += step;
    if (count_ == 0 || t - items_[static_cast<std::size_t>(head_)].t >= interval) take(ekf, t);
  }
  void clear() { count_ = 0; }
  bool active() const { return count_ > 0; }
  // See AngleEngine::rebaseTime: the snapshots' times move with the time origin.
  void rebaseTime(S offset) {
    for (auto& item : items_) item.t -= offset;
  }

  // The stop has ended at time t: `ekf` goes back to the newest snapshot at least `lag` old (the oldest kept
  // when none is) and re-predicts to the last stationary sample with the mean rate since. Returns the change of
  // θ it made (rad) and the time of the snapshot it went back to (s); false when there is nothing to roll back.
  bool rollBack(AngleEkf<S>& ekf, const Vector3<S>& v, S t, S lag, S rate_noise_density, S bias_walk,
                S& theta_change, S& snapshot_time) {
    if (count_ == 0) return false;
    int chosen = -1;
    for (int i = 0; i < count_; ++i) {
      const int index = (head_ - i + capacity) % capacity;
      chosen = index;
      if (t - items_[static_cast<std::size_t>(index)].t >= lag) break;
    }
    const Snapshot& snapshot = items_[static_cast<std::size_t>(chosen)];
    const S before = ekf.thetaUnwrapped();
    const S span = elapsed_ - snapshot.elapsed;
    ekf = snapshot.ekf;
    if (span > S(0)) {
      const Vector3<S> mean_rate = (rate_integral_ - snapshot.rate_integral) / span;
      ekf.predict(mean_rate, v, span, rate_noise_density, bias_walk);
    }
    theta_change = ekf.thetaUnwrapped() - before;
    snapshot_time = snapshot.t;
    count_ = 0;
    return true;
  }

 private:
  struct Snapshot {
    AngleEkf<S> ekf{};
    Vector3<S> rate_integral = Vector3<S>::Zero();  // rad, ∫rate dt since the stop began, at the snapshot
    S elapsed{};                                     // s, time since the stop began, at the snapshot
    S t{};                                           // s, sample time of the snapshot
  };
  void take(const AngleEkf<S>& ekf, S t) {
    head_ = count_ == 0 ? 0 : (head_ + 1) % capacity;
    if (count_ < capacity) ++count_;
    Snapshot& s = items_[static_cast<std::size_t>(head_)];
    s.ekf = ekf;
    s.rate_integral = rate_integral_;
    s.elapsed = elapsed_;
    s.t = t;
  }

  std::array<Snapshot, capacity> items_{};
  int count_ = 0, head_ = 0;
  Vector3<S> rate_integral_ = Vector3<S>::Zero();  // rad, since the stop began
  S elapsed_{};                                     // s, since the stop began
};

// The same lag for a stop's averages (its accelerometer mean becomes a calibration position, a zero or a
// refinement; its gyro mean a bias hint): sums of the stop snapshotted every `interval`, so that at the end of
// the stop the samples of its last `lag` seconds can be left out without storing them.
template <class S> struct SegmentSums {
  Vector3<S> accel = Vector3<S>::Zero();     // m/s², Σ(a − first reading)
  Vector3<S> gyro = Vector3<S>::Zero();      // rad/s, Σω
  Vector3<S> integral = Vector3<S>::Zero();  // rad, Σ rate integral (calibration handover)
  S samples{}, theta{}, theta_samples{};     // count, Σθ (rad) while the filter ran, its count
};

template <class S> class SegmentHistory {
 public:
  static constexpr int capacity = 24;  // capacity * interval must exceed lag

  void clear() { count_ = 0; }
  // See AngleEngine::rebaseTime.
  void rebaseTime(S offset) {
    for (auto& item : items_) item.t -= offset;
  }
  // After each stationary sample's sums.
  void add(const SegmentSums<S>& sums, S t, S interval) {
    if (count_ > 0 && t - items_[static_cast<std::size_t>(head_)].t < interval) return;
    head_ = count_ == 0 ? 0 : (head_ + 1) % capacity;
    if (count_ < capacity) ++count_;
    items_[static_cast<std::size_t>(head_)] = {sums, t};
  }
  // The sums without the stop's last `lag` seconds (at time t), keeping at least min_samples: the newest snapshot
  // at least lag old, or, when that one is too short, the oldest that is long enough. False: keep the sums whole.
  bool trimmed(S t, S lag, S min_samples, SegmentSums<S>& out) const {
    const Item* long_enough = nullptr;
    for (int i = 0; i < count_; ++i) {
      const Item& item = items_[static_cast<std::size_t>((head_ - i + capacity) % capacity)];
      if (t - item.t >= lag) {
        const Item* chosen = item.sums.samples >= min_samples ? &item : long_enough;
        if (!chosen) return false;
        out = chosen->sums;
        return true;
      }
      if (item.sums.samples >= min_samples) long_enough = &item;
    }
    return false;
  }

 private:
  struct Item {
    SegmentSums<S> sums{};
    S t{};
  };
  std::array<Item, capacity> items_{};
  int count_ = 0, head_ = 0;
};

}  // namespace rams::core
