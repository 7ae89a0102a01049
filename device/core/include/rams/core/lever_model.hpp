// The accelerometer while the surface moves: gravity plus the lever-arm terms of a hinge.
// A point at r from the hinge axis (r ⊥ v, constant in B) turning at ω = vᵀ(gyro - b) with dω/dt = α reads
//   a = R(θ, v)ᵀ ā₀ + α (v × r) + ω² v × (v × r) = R(θ, v)ᵀ ā₀ + α (v × r) - ω² r      (r ⊥ v)
// (the simulator's model, device/sim/simulator.hpp). With r = x e1 + y e2 in the plane basis of v
// (planeBasis: e1 × e2 = v, so v × e1 = e2 and v × e2 = -e1) the lever terms are linear in (x, y):
//   ∂a/∂x = α e2 - ω² e1,   ∂a/∂y = -α e1 - ω² e2,
// and (x, y) are states 4 and 5 of the EKF (angle_ekf.hpp), learnt while moving.
// α needs the future: it is the slope of the rate over a centred window of 2N+1 samples (mean rate of the N
// samples after minus that of the N before, over the difference of their mean times; it works on uneven steps).
// So the update is a delayed measurement of the centre sample c, N samples ago: θ_c = θ - Σ vᵀω dt + vᵀb T over
// the N newer samples (T their time), a function of the present state, applied now.
// The in-plane residual is split along v × r (where α's noise goes) and -r (where ω²'s goes): two scalar updates
// with independent noise (tangential and radial to gravity while r is not known yet).
//
// The noise of α is (w - U)/B: w and U the noise of the mean rate along v over the N samples after and before
// (variance σ²/N each), B the baseline. With an update every ~N samples, U is mostly last update's w (the same
// samples, but one), so α's noise is the first difference of one white sequence: it cancels in any sum of updates
// while each update alone counts it as new. So U is a state of the filter, u (angle_ekf.hpp), handled as
// correlated measurement noise with an augmented state (Bryson and Henrikson's problem; as in Simon, Optimal State
// Estimation, §7.1-7.2, the process noise made independent of the measurement's by subtracting the measurement):
//  - before an update, u := β u + e, e ~ N(0, (1 - β²) σ²/N): β = the share of this update's "before" samples that
//    were the last applied update's "after" samples (rateNoiseCarry; 0 after a refusal, a gap or a reset);
//  - the update along v × r is z = H x + a u - a w + n with a = |r|/B, so H has a in u's column and w, new, is in
//    the measurement's noise R;
//  - after it u must become w, which that noise holds: u := D (z - H x) + (w - D(z - H x)) with D = -a σ²/N / R,
//    the remainder independent of the measurement, of variance σ²/N - D² R (RateNoiseTransition). It is applied at
//    the next sample's prediction, so the filtered state of a sample is the one its measurement gave, and a
//    smoother finds it in the transition (AngleEngineState::Trace::rate_noise_row).
#pragma once

#include <array>
#include <cmath>

#include "rams/core/angle_ekf.hpp"
#include "rams/core/rotation.hpp"

namespace rams::core {

// The last 2N+1 samples the delayed update needs (no heap: a fixed ring).
template <class S> class LeverWindow {
 public:
  static constexpr int max_half = 15;  // N at most: 15 samples each side (15 ms at 1 kHz)
  static constexpr int capacity = 2 * max_half + 1;

  struct Row {
    S t{};                                    // s
    Vector3<S> gyro = Vector3<S>::Zero();     // rad/s, raw
    Vector3<S> accel = Vector3<S>::Zero();    // m/s²
    S increment{};                            // rad, vᵀ(rate) dt the prediction integrated at this sample
    S step{};                                 // s, the prediction's dt
    bool usable = false;                      // moving and not saturated: its accelerometer may be used
  };

  void clear() { count_ = 0; }
  // See AngleEngine::rebaseTime.
  void rebaseTime(S offset) {
    for (auto& item : items_) item.t -= offset;
  }
  void push(const Row& row) {
    head_ = (head_ + 1) % capacity;
    items_[static_cast<std::size_t>(head_)] = row;
    if (count_ < capacity) ++count_;
  }
  int count() const { return count_; }
  // The newest row's specific force is no reading (AngleEngine::accelNotRead).
  void dropNewestAccel() {
    if (count_ > 0) items_[static_cast<std::size_t>(head_)].usable = false;
  }
  // i samples back from the newest (0 = newest), i < count().
  const Row& back(int i) const { return items_[static_cast<std::size_t>((head_ - i + capacity) % capacity)]; }

 private:
  std::array<Row, capacity> items_{};
  int count_ = 0, head_ = 0;
};

// One delayed accelerometer update, as two scalar measurements of the present state.
template <class S> struct LeverMeasurement {
  using Vector = typename AngleEkf<S>::Vector;
  Vector H[2];                // along v × r (with a in u's column), along -r
  S innovation[2]{};          // m/s²
  S variance[2]{};            // m/s², sensor, the new window's mean-rate noise (w) and ω²'s (model noise not yet added)
  S projected[2]{};           // m/s², H P Hᵀ
  S fresh_gain{};             // m/s² per rad/s, a: how w (the "after" window's mean-rate noise) enters measurement 0
  S after_first{}, after_last{};  // s, times of the oldest and newest of the "after" samples (rateNoiseCarry)
};

// How u becomes the applied update's w at the next sample: u := row·(x - from) + input + noise of this variance
// (AngleEkf::transformRateNoise), x the sample's state after all its updates: row = -D H, input = D times the
// innovation at `from`, the state the measurement was linearised at (differences: no cancellation in float).
template <class S> struct RateNoiseTransition {
  typename AngleEkf<S>::Vector row = AngleEkf<S>::Vector::Zero();
  typename AngleEkf<S>::Vector from = AngleEkf<S>::Vector::Zero();
  S input{};     // rad/s
  S variance{};  // (rad/s)²
};

// β of the header: the share of the window's N "before" samples whose times lie in [after_first, after_last], the
// last applied update's "after" samples (none: after_first > after_last).
template <class S> S rateNoiseCarry(const LeverWindow<S>& window, int half, S after_first, S after_last) {
  int shared = 0;
  for (int i = 0; i < half; ++i) {
    const S t = window.back(half + 1 + i).t;
    if (t >= after_first && t <= after_last) ++shared;
  }
  return S(shared) / S(half);
}

// The centre sample's measurement from a window of 2·half+1 rows (window.count() must be at least that).
// centre: gravity-circle centre of the model (AngleEngine::modelCentre), zero_accel: ā₀; rate_variance: per
// sample variance of one gyro channel (rad/s)², accel_variance: per sample, per channel (m/s²)². The ekf's u must be
// this update's U already (u := β u + e applied).
template <class S>
LeverMeasurement<S> leverMeasurement(const AngleEkf<S>& ekf, const LeverWindow<S>& window, int half,
                                     const Vector3<S>& v, const Vector3<S>& centre, const Vector3<S>& zero_accel,
                                     S accel_variance, S rate_variance) {
  using Row = typename LeverWindow<S>::Row;
  LeverMeasurement<S> m;
  S delta{}, span{}, after_rate{}, after_t{}, before_rate{}, before_t{};
  for (int i = 0; i < half; ++i) {
    const Row& newer = window.back(i);
    const Row& older = window.back(half + 1 + i);
    delta += newer.increment;
    span += newer.step;
    after_rate += v.dot(newer.gyro);
    after_t += newer.t;
    before_rate += v.dot(older.gyro);
    before_t += older.t;
  }
  m.after_first = window.back(half - 1).t;
  m.after_last = window.back(0).t;
  const Row& c = window.back(half);
  const S n = S(half);
  const S baseline = (after_t - before_t) / n;  // s, between the two mean times
  const S alpha = (after_rate - before_rate) / n / baseline;
  const S omega = v.dot(c.gyro - ekf.bias());
  const S theta_c = ekf.theta() - delta + v.dot(ekf.bias()) * span;

  Vector3<S> e1, e2;
  planeBasis<S>(v, e1, e2);
  const Vector2<S>& r = ekf.lever();
  const Vector3<S> lever = r(0) * e1 + r(1) * e2;
  const Vector3<S> d_dx = alpha * e2 - omega * omega * e1;
  const Vector3<S> d_dy = -alpha * e1 - omega * omega * e2;
  const Vector3<S> gravity = rotateBack<S>(theta_c, v, perpendicularPart<S>(zero_accel - centre, v));
  const Vector3<S> residual = perpendicularPart<S>(c.accel - centre, v) - gravity - (alpha * v.cross(lever) - omega * omega * lever);
  const S g = gravity.norm();
  const Vector3<S> radial = gravity / std::max(g, S(1e-6));
  const Vector3<S> tangential = radial.cross(v);  // ∂g/∂θ = g × v
  const S length = lever.norm();
  const bool known = length > S(1e-6);
  const Vector3<S> along_alpha = known ? Vector3<S>(v.cross(lever) / length) : tangential;
  const Vector3<S> directions[2] = {along_alpha, known ? Vector3<S>(v.cross(along_alpha)) : radial};
  // ω's bias dependence (∂ω/∂b = -v) through -ω² r, and θ_c's (+vT) through g.
  const Vector3<S> d_domega = -S(2) * omega * lever;
  // α's noise (w - U) a along v × r (U is the state u), ω²'s (2 ω δω) |r| along -r.
  const S mean_variance = rate_variance / n;
  m.fresh_gain = length / baseline;
  const S added[2] = {m.fresh_gain * m.fresh_gain * mean_variance, S(4) * omega * omega * rate_variance * length * length};
  for (int k = 0; k < 2; ++k) {
    typename LeverMeasurement<S>::Vector& H = m.H[k];
    const S along_theta = g * tangential.dot(directions[k]);
    H(0) = along_theta;
    H.template segment<3>(1) = (along_theta * span - d_domega.dot(directions[k])) * v;
    H(4) = d_dx.dot(directions[k]);
    H(5) = d_dy.dot(directions[k]);
    H(AngleEkf<S>::rate_noise_index) = k == 0 ? m.fresh_gain : S(0);
    m.innovation[k] = residual.dot(directions[k]) - H(AngleEkf<S>::rate_noise_index) * ekf.rateNoise();
    m.variance[k] = accel_variance + added[k];
    m.projected[k] = ekf.projectedVariance(H);
  }
  return m;
}

}  // namespace rams::core
