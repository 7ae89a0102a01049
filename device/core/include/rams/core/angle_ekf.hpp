// The EKF of §3.3 with state x = [theta, b] (eq. 24; b the 3-axis gyro bias). Every measurement is applied as
// a scalar update in Joseph form (no matrix inverse): the 3-D accelerometer update of eqs. 29-33 with V = σ² I
// has rank-one H = [h', 0], and K = P Hᵀ (H P Hᵀ + V)⁻¹ then reduces exactly to the scalar measurement
// z = h'·(a - h)/|h'|² with variance σ²/|h'|² (Sherman-Morrison), so the result is that of eqs. 30-32.
#pragma once

#include <cmath>

#include "rams/core/rotation.hpp"

namespace rams::core {

template <class S> class AngleEkf {
 public:
  using Vector4 = Eigen::Matrix<S, 4, 1>;
  using Matrix4 = Eigen::Matrix<S, 4, 4>;

  // theta in rad, bias in rad/s, standard deviations of both as the initial covariance.
  void reset(S theta, const Vector3<S>& bias, S theta_sigma, S bias_sigma) {
    turns_ = 0;
    theta_ = S(0);
    shiftTheta(theta);
    bias_ = bias;
    P_.setZero();
    P_(0, 0) = theta_sigma * theta_sigma;
    P_.template bottomRightCorner<3, 3>() = Matrix3<S>::Identity() * (bias_sigma * bias_sigma);
  }

  // Eqs. 25-28: theta += vᵀ(ω - b) dt, b constant. rate_noise_density: rad/s/√Hz (so σ_θ² Δt² = density² Δt);
  // bias_walk: rad/s/√s.
  void predict(const Vector3<S>& rate, const Vector3<S>& v, S dt, S rate_noise_density, S bias_walk) {
    theta_ += v.dot(rate - bias_) * dt;
    // F = [[1, -vᵀdt], [0, I]]; P = F P Fᵀ + Q written out (F is identity but for one row).
    const Vector3<S> g = -dt * v;
    const Eigen::Matrix<S, 1, 3> row = P_.template block<1, 3>(0, 1) + g.transpose() * P_.template bottomRightCorner<3, 3>();
    const S p00 = P_(0, 0) + S(2) * P_.template block<1, 3>(0, 1).dot(g.transpose()) +
                  g.dot(P_.template bottomRightCorner<3, 3>() * g);
    P_(0, 0) = p00 + rate_noise_density * rate_noise_density * dt;
    P_.template block<1, 3>(0, 1) = row;
    P_.template block<3, 1>(1, 0) = row.transpose();
    const S qb = bias_walk * bias_walk * dt;
    P_(1, 1) += qb;
    P_(2, 2) += qb;
    P_(3, 3) += qb;
    normaliseTheta();
  }

  // Scalar measurement z = H x + n, n ~ N(0, variance), given as its innovation z - H x. Joseph form:
  // P = (I - K H) P (I - K H)ᵀ + K variance Kᵀ, expanded so it costs O(n²).
  void update(const Vector4& H, S innovation, S variance) {
    const Vector4 PH = P_ * H;
    const S hph = H.dot(PH);
    const S s = hph + variance;
    if (!(s > S(0))) return;
    const Vector4 K = PH / s;
    theta_ += K(0) * innovation;
    bias_ += K.template tail<3>() * innovation;
    P_ += -K * PH.transpose() - PH * K.transpose() + s * (K * K.transpose());
    P_ = S(0.5) * (P_ + P_.transpose());
    normaliseTheta();
  }

  void updateAngle(S innovation, S variance) { update(Vector4(S(1), S(0), S(0), S(0)), innovation, variance); }
  // Zero-angular-rate update of bias component i (0..2): true rate is zero, so ω_i = b_i + n.
  void updateBias(int i, S innovation, S variance) {
    Vector4 H = Vector4::Zero();
    H(1 + i) = S(1);
    update(H, innovation, variance);
  }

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
  const Matrix4& covariance() const { return P_; }

 private:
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
  Matrix4 P_ = Matrix4::Zero();
};

}  // namespace rams::core
