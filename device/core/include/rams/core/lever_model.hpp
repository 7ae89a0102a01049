// The accelerometer while the surface moves: gravity plus the lever-arm terms of a hinge.
// A point at r from the hinge axis (r ⊥ v, constant in B) turning at ω = vᵀ(gyro - b) with dω/dt = α reads
//   a = R(θ, v)ᵀ ā₀ + α (v × r) + ω² v × (v × r) = R(θ, v)ᵀ ā₀ + α (v × r) - ω² r      (r ⊥ v)
// (the simulator's model, device/sim/simulator.hpp). With r = x e1 + y e2 in the plane basis of v
// (planeBasis: e1 × e2 = v, so v × e1 = e2 and v × e2 = -e1) the lever terms are linear in (x, y):
//   ∂a/∂x = α e2 - ω² e1,   ∂a/∂y = -α e1 - ω² e2,
// and (x, y) are the last two states of the EKF (angle_ekf.hpp), learnt while moving.
// α needs the future: it is the slope of the rate over a centred window of 2N+1 samples (mean rate of the N
// samples after minus that of the N before, over the difference of their mean times; it works on uneven steps).
// So the update is a delayed measurement of the centre sample c, N samples ago: θ_c = θ - Σ vᵀω dt + vᵀb T over
// the N newer samples (T their time), a function of the present state, applied now.
// The in-plane residual is split into its tangential (along ∂g/∂θ = g × v) and radial parts: two scalar updates.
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
  // i samples back from the newest (0 = newest), i < count().
  const Row& back(int i) const { return items_[static_cast<std::size_t>((head_ - i + capacity) % capacity)]; }

 private:
  std::array<Row, capacity> items_{};
  int count_ = 0, head_ = 0;
};

// One delayed accelerometer update, as two scalar measurements of the present state.
template <class S> struct LeverMeasurement {
  using Vector = typename AngleEkf<S>::Vector;
  Vector H[2];                // tangential, radial
  S innovation[2]{};          // m/s²
  S variance[2]{};            // m/s², sensor and rate-derivative noise (model noise not yet added)
  S projected[2]{};           // m/s², H P Hᵀ
};

// The centre sample's measurement from a window of 2·half+1 rows (window.count() must be at least that).
// centre: gravity-circle centre of the model (AngleEngine::modelCentre), zero_accel: ā₀; rate_variance: per
// sample variance of one gyro channel (rad/s)², accel_variance: per sample, per channel (m/s²)².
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
  // ω's bias dependence (∂ω/∂b = -v) through -ω² r, and θ_c's (+vT) through g.
  const Vector3<S> d_domega = -S(2) * omega * lever;
  const Vector3<S> directions[2] = {tangential, radial};
  // Noise of α (difference of two means of N samples) and of ω², along the lever terms.
  const S alpha_variance = S(2) * rate_variance / (n * baseline * baseline);
  const S lever_variance = lever.squaredNorm() * (alpha_variance + S(4) * omega * omega * rate_variance);
  for (int k = 0; k < 2; ++k) {
    typename LeverMeasurement<S>::Vector& H = m.H[k];
    H.setZero();
    H(0) = k == 0 ? g : S(0);
    H.template segment<3>(1) = (k == 0 ? g * span : S(0)) * v - d_domega.dot(directions[k]) * v;
    H(4) = d_dx.dot(directions[k]);
    H(5) = d_dy.dot(directions[k]);
    m.innovation[k] = residual.dot(directions[k]);
    m.variance[k] = accel_variance + lever_variance;
    m.projected[k] = ekf.projectedVariance(H);
  }
  return m;
}

}  // namespace rams::core
