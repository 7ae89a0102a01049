// The EKF of §3.3 with state x = [theta, b, r] (eq. 24; b the 3-axis gyro bias) and, beyond the paper, r = the
// lever arm's two coordinates in the plane perpendicular to the hinge axis (lever_model.hpp: what the
// accelerometer sees besides gravity while the surface moves). r is constant (no process noise but lever_walk);
// with zero variance (paper mode, or before the lever model is used) it never moves and the filter is the
// paper's [theta, b]. Every measurement is applied as a scalar update in Joseph form (no matrix inverse): the
// 3-D accelerometer update of eqs. 29-33 with V = σ² I has rank-one H = [h', 0], and K = P Hᵀ (H P Hᵀ + V)⁻¹
// then reduces exactly to the scalar measurement z = h'·(a - h)/|h'|² with variance σ²/|h'|²
// (Sherman-Morrison), so the result is that of eqs. 30-32.
#pragma once

#include <cmath>

#include "rams/core/rotation.hpp"

namespace rams::core {

template <class S> class AngleEkf {
 public:
  static constexpr int size = 6;  // θ, b (3), r (2)
  using Vector = Eigen::Matrix<S, size, 1>;
  using Matrix = Eigen::Matrix<S, size, size>;

  // theta in rad, bias in rad/s, standard deviations of both as the initial covariance. The lever arm and its
  // variance are a property of the mounting and stay (uncorrelated with the new θ and b).
  void reset(S theta, const Vector3<S>& bias, S theta_sigma, S bias_sigma) {
    turns_ = 0;
    theta_ = S(0);
    shiftTheta(theta);
    bias_ = bias;
    const Matrix2 lever = P_.template bottomRightCorner<2, 2>();
    P_.setZero();
    P_(0, 0) = theta_sigma * theta_sigma;
    P_.template block<3, 3>(1, 1) = Matrix3<S>::Identity() * (bias_sigma * bias_sigma);
    P_.template bottomRightCorner<2, 2>() = lever;
  }
  // A new axis (new plane basis): the lever arm is unknown again, r = 0 with this 1-sigma per coordinate (m).
  void resetLever(S sigma) {
    lever_.setZero();
    P_.template block<size, 2>(0, 4).setZero();
    P_.template block<2, size>(4, 0).setZero();
    P_.template bottomRightCorner<2, 2>() = Matrix2::Identity() * (sigma * sigma);
  }

  // Eqs. 25-28: theta += vᵀ(ω - b) dt, b constant. rate_noise_density: rad/s/√Hz (so σ_θ² Δt² = density² Δt);
  // bias_walk: rad/s/√s.
  void predict(const Vector3<S>& rate, const Vector3<S>& v, S dt, S rate_noise_density, S bias_walk) {
    theta_ += v.dot(rate - bias_) * dt;
    // F = transition(v, dt) = [[1, -vᵀdt, 0], [0, I, 0], [0, 0, I]]; P = F P Fᵀ + Q written out (F is identity
    // but for one row).
    const Vector3<S> g = -dt * v;
    const Eigen::Matrix<S, 1, 3> row = P_.template block<1, 3>(0, 1) + g.transpose() * P_.template block<3, 3>(1, 1);
    const Eigen::Matrix<S, 1, 2> lever_row = P_.template block<1, 2>(0, 4) + g.transpose() * P_.template block<3, 2>(1, 4);
    const S p00 = P_(0, 0) + S(2) * P_.template block<1, 3>(0, 1).dot(g.transpose()) +
                  g.dot(P_.template block<3, 3>(1, 1) * g);
    P_(0, 0) = p00 + rate_noise_density * rate_noise_density * dt;
    P_.template block<1, 3>(0, 1) = row;
    P_.template block<3, 1>(1, 0) = row.transpose();
    P_.template block<1, 2>(0, 4) = lever_row;
    P_.template block<2, 1>(4, 0) = lever_row.transpose();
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
  const Vector3<S>& bias() const { return bias_; }
  const Vector2<S>& lever() const { return lever_; }  // m, in the plane basis of the axis (lever_model.hpp)
  const Matrix& covariance() const { return P_; }
  Vector state() const {  // [θ unwrapped, b, r]
    Vector x;
    x << thetaUnwrapped(), bias_, lever_;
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
    lever_ += K.template tail<2>() * innovation;
    P_ += -K * PH.transpose() - PH * K.transpose() + s * (K * K.transpose());
    P_ = S(0.5) * (P_ + P_.transpose());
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
  Matrix P_ = Matrix::Zero();
};

}  // namespace rams::core
