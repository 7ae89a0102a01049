// The EKF of §3.3 with state x = [theta, b, r, u] (eq. 24; b the 3-axis gyro bias) and, beyond the paper, r = the
// lever arm's two coordinates in the plane perpendicular to the hinge axis (lever_model.hpp: what the
// accelerometer sees besides gravity while the surface moves), and u = the noise of the mean rate along the axis
// over the last moving update's window (lever_model.hpp: consecutive moving updates share it, so it is a state,
// not white measurement noise). r is constant (no process noise but lever_walk); with zero variance (paper mode,
// or before the lever model is used) it never moves and the filter is the paper's [theta, b]. u changes only at a
// moving update (transformRateNoise). Every measurement is applied as a scalar update in Joseph form (no matrix
// inverse): the 3-D accelerometer update of eqs. 29-33 with V = σ² I has rank-one H = [h', 0], and
// K = P Hᵀ (H P Hᵀ + V)⁻¹ then reduces exactly to the scalar measurement z = h'·(a - h)/|h'|² with variance
// σ²/|h'|² (Sherman-Morrison), so the result is that of eqs. 30-32.
#pragma once

#include <cmath>

#include "rams/core/rotation.hpp"

namespace rams::core {

template <class S> class AngleEkf {
 public:
  static constexpr int size = 7;  // θ, b (3), r (2), u
  static constexpr int rate_noise_index = 6;
  using Vector = Eigen::Matrix<S, size, 1>;
  using Matrix = Eigen::Matrix<S, size, size>;

  // theta in rad, bias in rad/s, standard deviations of both as the initial covariance. The lever arm and its
  // variance are a property of the mounting and stay (uncorrelated with the new θ and b); u is 0 and known (the
  // next moving update draws it afresh).
  void reset(S theta, const Vector3<S>& bias, S theta_sigma, S bias_sigma) {
    turns_ = 0;
    theta_ = S(0);
    shiftTheta(theta);
    bias_ = bias;
    rate_noise_ = S(0);
    const Matrix2 lever = P_.template block<2, 2>(4, 4);
    P_.setZero();
    P_(0, 0) = theta_sigma * theta_sigma;
    P_.template block<3, 3>(1, 1) = Matrix3<S>::Identity() * (bias_sigma * bias_sigma);
    P_.template block<2, 2>(4, 4) = lever;
  }
  // A new axis (new plane basis): the lever arm is unknown again, r = 0 with this 1-sigma per coordinate (m).
  void resetLever(S sigma) {
    lever_.setZero();
    P_.template block<size, 2>(0, 4).setZero();
    P_.template block<2, size>(4, 0).setZero();
    P_.template block<2, 2>(4, 4) = Matrix2::Identity() * (sigma * sigma);
  }

  // Eqs. 25-28: theta += vᵀ(ω - b) dt, b constant. rate_noise_density: rad/s/√Hz (so σ_θ² Δt² = density² Δt);
  // bias_walk: rad/s/√s.
  void predict(const Vector3<S>& rate, const Vector3<S>& v, S dt, S rate_noise_density, S bias_walk) {
    theta_ += v.dot(rate - bias_) * dt;
    // F = transition(v, dt) = [[1, -vᵀdt, 0], [0, I, 0], [0, 0, I]]; P = F P Fᵀ + Q written out (F is identity
    // but for row 0: P's row 0 becomes row 0 + gᵀ P_b, then its (0, 0) the same again along the columns).
    const Vector3<S> g = -dt * v;
    const Eigen::Matrix<S, 1, size> row = P_.row(0) + g.transpose() * P_.template block<3, size>(1, 0);
    const S p00 = row(0) + row.template segment<3>(1).dot(g);
    P_.row(0) = row;
    P_.col(0) = row.transpose();
    P_(0, 0) = p00 + rate_noise_density * rate_noise_density * dt;
    const S qb = bias_walk * bias_walk * dt;
    P_(1, 1) += qb;
    P_(2, 2) += qb;
    P_(3, 3) += qb;
    normaliseTheta();
  }
  // The F of predict() over dt (for a smoother that runs on the filter's record).
  static Matrix transition(const Vector3<S>& v, S dt) {
    Matrix F = Matrix::Identity();
    F.template block<1, 3>(0, 1) = -dt * v.transpose();
    return F;
  }
  // u's transition at a moving update, u := row·x + mean - row·x̂ + w with w ~ N(0, variance) (row: F's row of u,
  // the other rows identity; mean: the new u's mean): P = F P Fᵀ + Q. lever_model.hpp says which rows it takes.
  void transformRateNoise(const Vector& row, S mean, S variance) {
    const Vector pr = P_ * row;
    const S prp = row.dot(pr);
    P_.row(rate_noise_index) = pr.transpose();
    P_.col(rate_noise_index) = pr;
    P_(rate_noise_index, rate_noise_index) = prp + variance;
    rate_noise_ = mean;
  }
  // The lever arm's process noise: r may drift by lever_walk (m/√s), so that an axis refinement or a slightly
  // flexible mounting does not freeze a wrong r. Only where the lever model is used.
  void walkLever(S lever_walk, S dt) {
    const S q = lever_walk * lever_walk * dt;
    P_(4, 4) += q;
    P_(5, 5) += q;
  }

  // Scalar measurement z = H x + n, n ~ N(0, variance), given as its innovation z - H x. Joseph form:
  // P = (I - K H) P (I - K H)ᵀ + K variance Kᵀ, expanded so it costs O(n²).
  void update(const Vector& H, S innovation, S variance) { updateWith(P_ * H, H, innovation, variance); }

  // H = unit vector i: P H is P's column, no product.
  void updateAngle(S innovation, S variance) { updateWith(P_.col(0), Vector::Unit(0), innovation, variance); }
  // Zero-angular-rate update of bias component i (0..2): true rate is zero, so ω_i = b_i + n.
  void updateBias(int i, S innovation, S variance) {
    updateWith(P_.col(1 + i), Vector::Unit(1 + i), innovation, variance);
  }
  // H P Hᵀ of a measurement: what the state's uncertainty adds to its innovation variance (gates).
  S projectedVariance(const Vector& H) const { return H.dot(P_ * H); }

  // Moves theta by delta without changing its uncertainty (re-referencing after an axis refinement).
  void shiftTheta(S delta) {
    theta_ += delta;
    normaliseTheta();
  }
  void inflateAngleVariance(S variance) { P_(0, 0) += variance; }

  S theta() const { return theta_; }  // rad, (-pi, pi]
  S thetaUnwrapped() const { return S(2) * pi<S> * S(turns_) + theta_; }
  S thetaSigma() const { return std::sqrt(std::max(P_(0, 0), S(0))); }
  S meanBiasVariance() const { return P_.template block<3, 3>(1, 1).trace() / S(3); }  // (rad/s)², of the 3 axes
  const Vector3<S>& bias() const { return bias_; }
  const Vector2<S>& lever() const { return lever_; }  // m, in the plane basis of the axis (lever_model.hpp)
  S rateNoise() const { return rate_noise_; }         // rad/s, u
  const Matrix& covariance() const { return P_; }
  Vector state() const {  // [θ unwrapped, b, r, u]
    Vector x;
    x << thetaUnwrapped(), bias_, lever_, rate_noise_;
    return x;
  }

 private:
  using Matrix2 = Eigen::Matrix<S, 2, 2>;
  void updateWith(const Vector PH, const Vector& H, S innovation, S variance) {
    const S hph = H.dot(PH);
    const S s = hph + variance;
    if (!(s > S(0))) return;
    const Vector K = PH / s;
    theta_ += K(0) * innovation;
    bias_ += K.template segment<3>(1) * innovation;
    lever_ += K.template segment<2>(4) * innovation;
    rate_noise_ += K(rate_noise_index) * innovation;
    // P is symmetric (every change to it here writes both triangles alike): one triangle computed, mirrored.
    for (int i = 0; i < size; ++i) {
      for (int j = 0; j <= i; ++j) {
        const S value = P_(i, j) - K(i) * PH(j) - PH(i) * K(j) + s * K(i) * K(j);
        P_(i, j) = value;
        P_(j, i) = value;
      }
    }
    normaliseTheta();
  }

  // Whole turns live in an integer so that float keeps its resolution after many revolutions.
  void normaliseTheta() {
    if (theta_ > pi<S>) {
      theta_ -= S(2) * pi<S>;
      ++turns_;
    } else if (theta_ <= -pi<S>) {
      theta_ += S(2) * pi<S>;
      --turns_;
    }
    if (theta_ > pi<S> || theta_ <= -pi<S>) {  // large jumps (shiftTheta): rare, exact
      const S w = wrapAngle(theta_);
      turns_ += static_cast<int32_t>(std::lround((theta_ - w) / (S(2) * pi<S>)));
      theta_ = w;
    }
  }

  S theta_{};
  int32_t turns_ = 0;
  Vector3<S> bias_ = Vector3<S>::Zero();
  Vector2<S> lever_ = Vector2<S>::Zero();
  S rate_noise_{};
  Matrix P_ = Matrix::Zero();
};

}  // namespace rams::core
