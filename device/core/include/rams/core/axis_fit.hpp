// Axis from stationary gravity: eq. 23, its least-squares generalisation (plane fit over N >= 3 positions),
// the gravity-circle centre, and the axis seen by the gyroscope during motion (eq. 19).
#pragma once

#include <array>
#include <cmath>
#include <limits>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

#include "rams/core/calibration_types.hpp"
#include "rams/core/rotation.hpp"

namespace rams::core {

// The mean accelerometer reading of one stationary position.
template <class S> struct PositionMean {
  Vector3<S> accel = Vector3<S>::Zero();  // m/s², mean over the stop
  S samples{};                            // number of samples averaged (weight)
  S theta{};                              // rad, engine angle at the stop (online refinement only)
};

template <class S, int Capacity> struct PositionSet {
  std::array<PositionMean<S>, Capacity> items{};
  int count = 0;
  void clear() { count = 0; }
  bool full() const { return count == Capacity; }
  void add(const PositionMean<S>& p) {
    if (!full()) items[static_cast<std::size_t>(count++)] = p;
  }
  // Folds p into position i (weighted mean).
  void merge(int i, const PositionMean<S>& p) {
    PositionMean<S>& q = items[static_cast<std::size_t>(i)];
    const S n = q.samples + p.samples;
    q.accel = (q.accel * q.samples + p.accel * p.samples) / n;
    q.theta = q.theta + wrapAngle(p.theta - q.theta) * p.samples / n;
    q.samples = n;
  }
};

// Eq. 23 exactly (three positions, paper): v = ± (a1 - a0) × (a2 - a1) / ||...||, sign by §2.1.
template <class S> Vector3<S> axisFromThreePositions(const Vector3<S>& a0, const Vector3<S>& a1, const Vector3<S>& a2) {
  const Vector3<S> n = (a1 - a0).cross(a2 - a1);
  const S norm = n.norm();
  return norm > S(0) ? canonicalAxis<S>(n / norm) : Vector3<S>::Zero();
}

template <class S> struct PlaneFit {
  Vector3<S> normal = Vector3<S>::Zero();  // unit, §2.1 sign
  S residual_rms{};                        // m/s², weighted RMS distance of the points from the plane
  S axis_sigma = std::numeric_limits<S>::infinity();  // rad, predicted 1-sigma error of the normal
  bool valid = false;
};

// Least-squares plane through weighted points: the normal is the eigenvector of the smallest eigenvalue of the
// weighted scatter matrix. With three points this is eq. 23. sample_sigma: m/s², per-sample accel noise.
template <class S, int Capacity>
PlaneFit<S> fitPlane(const PositionSet<S, Capacity>& set, S sample_sigma) {
  PlaneFit<S> fit;
  if (set.count < 3) return fit;
  S weight = S(0);
  Vector3<S> centroid = Vector3<S>::Zero();
  for (int i = 0; i < set.count; ++i) {
    const auto& p = set.items[static_cast<std::size_t>(i)];
    centroid += p.samples * p.accel;
    weight += p.samples;
  }
  centroid /= weight;
  Matrix3<S> scatter = Matrix3<S>::Zero();
  for (int i = 0; i < set.count; ++i) {
    const auto& p = set.items[static_cast<std::size_t>(i)];
    const Vector3<S> d = p.accel - centroid;
    scatter += p.samples * (d * d.transpose());
  }
  Eigen::SelfAdjointEigenSolver<Matrix3<S>> solver(scatter);
  if (solver.info() != Eigen::Success) return fit;
  const Vector3<S> lambda = solver.eigenvalues();  // ascending
  if (!(lambda(1) > S(0))) return fit;
  fit.normal = canonicalAxis<S>(solver.eigenvectors().col(0).normalized());
  fit.residual_rms = std::sqrt(std::max(lambda(0), S(0)) / weight);
  // Small-angle tilt of the normal towards eigenvector k has variance sigma² / lambda_k (samples weighted).
  fit.axis_sigma = sample_sigma * std::sqrt(S(1) / lambda(1) + S(1) / lambda(2));
  fit.valid = true;
  return fit;
}

template <class S> struct CircleFit {
  Vector3<S> centre = Vector3<S>::Zero();  // m/s², in B
  S centre_sigma = std::numeric_limits<S>::infinity();  // m/s², predicted 1-sigma (largest in-plane direction)
  S radius{};                              // m/s²
  bool valid = false;
};

// Centre of the gravity circle about unit axis v (a constant accelerometer bias moves it off the axis line).
// Linear (Kåsa) fit in the plane: 2 p·c + k = |p|², k = r² - |c|², with a Gaussian prior c ~ N(0, prior²) per
// in-plane axis. The prior keeps the badly observed direction (radial, when the stops are clustered) at the
// paper model, while well-spread stops determine the centre fully.
template <class S, int Capacity>
CircleFit<S> fitCircleCentre(const PositionSet<S, Capacity>& set, const Vector3<S>& v, S sample_sigma, S prior_sigma) {
  CircleFit<S> fit;
  if (set.count < 1 || !(prior_sigma > S(0))) return fit;
  Vector3<S> e1, e2;
  planeBasis(v, e1, e2);
  S radius = S(0), height = S(0), weight = S(0);
  for (int i = 0; i < set.count; ++i) {
    const auto& p = set.items[static_cast<std::size_t>(i)];
    radius += p.samples * perpendicularPart(p.accel, v).norm();
    height += p.samples * v.dot(p.accel);
    weight += p.samples;
  }
  radius /= weight;
  height /= weight;
  if (!(radius > S(0))) return fit;
  const S equation_sigma_squared = S(4) * radius * radius * sample_sigma * sample_sigma;
  Matrix3<S> normal = Matrix3<S>::Zero();
  Vector3<S> rhs = Vector3<S>::Zero();
  for (int i = 0; i < set.count; ++i) {
    const auto& p = set.items[static_cast<std::size_t>(i)];
    const Vector2<S> q(e1.dot(p.accel), e2.dot(p.accel));
    const Vector3<S> row(S(2) * q.x(), S(2) * q.y(), S(1));
    const S w = p.samples / equation_sigma_squared;
    normal += w * (row * row.transpose());
    rhs += w * row * q.squaredNorm();
  }
  const S prior_weight = S(1) / (prior_sigma * prior_sigma);
  normal(0, 0) += prior_weight;
  normal(1, 1) += prior_weight;
  // The radius term k is unconstrained; with one position only, tie it loosely so the system stays regular.
  normal(2, 2) += S(1e-12) * (normal(0, 0) + normal(1, 1));
  Eigen::LDLT<Matrix3<S>> ldlt(normal);
  if (ldlt.info() != Eigen::Success) return fit;
  const Vector3<S> u = ldlt.solve(rhs);
  // The centre's covariance: the first two columns of normal⁻¹, one vector solve each (a matrix right-hand side
  // pulls Eigen's blocked triangular solver into the firmware, ~3 KiB of flash, for the same result).
  Eigen::Matrix<S, 2, 2> c2;
  for (int i = 0; i < 2; ++i) c2.col(i) = ldlt.solve(Vector3<S>::Unit(i)).template head<2>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<S, 2, 2>> es(c2);
  fit.centre = height * v + u(0) * e1 + u(1) * e2;
  fit.centre_sigma = std::sqrt(std::max(es.eigenvalues()(1), S(0)));
  fit.radius = std::sqrt(std::max(u(2) + u(0) * u(0) + u(1) * u(1), S(0)));
  fit.valid = std::isfinite(fit.centre_sigma) && fit.centre.allFinite();
  return fit;
}

// Rotation about v between the first position and each other one, with the given circle centre.
template <class S, int Capacity>
S positionSpread(const PositionSet<S, Capacity>& set, const Vector3<S>& v, const Vector3<S>& centre,
                 S& min_separation_out) {
  S lo = S(0), hi = S(0);
  std::array<S, Capacity> angles{};
  const Vector3<S> reference = set.items[0].accel - centre;
  for (int i = 0; i < set.count; ++i) {
    const S a = angleAbout<S>(v, reference, set.items[static_cast<std::size_t>(i)].accel - centre);
    angles[static_cast<std::size_t>(i)] = a;
    lo = std::min(lo, a);
    hi = std::max(hi, a);
  }
  S min_sep = std::numeric_limits<S>::infinity();
  for (int i = 0; i < set.count; ++i)
    for (int j = i + 1; j < set.count; ++j)
      min_sep = std::min(min_sep, std::abs(wrapAngle(angles[static_cast<std::size_t>(i)] -
                                                     angles[static_cast<std::size_t>(j)])));
  min_separation_out = min_sep;
  return hi - lo;
}

// Eq. 19: while rotating, ω - b is parallel to v. Accumulates the rate scatter; its principal eigenvector is
// the axis seen by the gyroscope.
template <class S> class GyroAxisAccumulator {
 public:
  void reset() {
    scatter_.setZero();
    rotation_ = S(0);
    first_move_.setZero();
  }
  // rate: bias-corrected gyro, rad/s; dt: s; samples slower than min_rate (rad/s) are noise-dominated and skipped.
  void add(const Vector3<S>& rate, S dt, S min_rate) {
    const S speed = rate.norm();
    if (speed < min_rate) return;
    scatter_ += dt * (rate * rate.transpose());
    rotation_ += speed * dt;
    if (first_move_.norm() < kFirstMove) first_move_ += dt * rate;
  }
  S rotation() const { return rotation_; }  // rad, total rotation accumulated
  // Share of the rate energy off the principal direction, 0 (one axis) .. 2/3 (none): λ₁+λ₂ over the trace.
  S offAxisShare() const {
    Eigen::SelfAdjointEigenSolver<Matrix3<S>> solver(scatter_);
    const S total = solver.eigenvalues().sum();
    return total > S(0) ? (solver.eigenvalues()(0) + solver.eigenvalues()(1)) / total : S(1);
  }
  Vector3<S> axis() const {  // §2.1 sign
    Eigen::SelfAdjointEigenSolver<Matrix3<S>> solver(scatter_);
    return canonicalAxis<S>(solver.eigenvectors().col(2).normalized());
  }
  // The same axis, signed so that the first move turned the positive way (see orientByFirstMove).
  Vector3<S> axisAlongFirstMove() const {
    const Vector3<S> v = axis();
    return v.dot(first_move_) < S(0) ? Vector3<S>(-v) : v;
  }

 private:
  static constexpr S kFirstMove = degrees(S(5));  // rad, rotation that makes up the first move
  Matrix3<S> scatter_ = Matrix3<S>::Zero();
  S rotation_{};
  Vector3<S> first_move_ = Vector3<S>::Zero();  // rad, ∫(ω − b)dt until it reaches kFirstMove
};

}  // namespace rams::core
