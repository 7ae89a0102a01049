// Axis-angle helpers: eq. 2, the sign convention of §2.1 and angles about an axis.
#pragma once

#include <cmath>

#include "rams/core/types.hpp"

namespace rams::core {

template <class S> Matrix3<S> skew(const Vector3<S>& u) {
  Matrix3<S> m;
  m << S(0), -u.z(), u.y(), u.z(), S(0), -u.x(), -u.y(), u.x(), S(0);
  return m;
}

// Eq. 2: R(theta, u) = cos(theta) I + sin(theta) [u]x + (1 - cos(theta)) u uᵀ, u a unit vector.
template <class S> Matrix3<S> rotationMatrix(S theta, const Vector3<S>& u) {
  const S c = std::cos(theta);
  const S s = std::sin(theta);
  return c * Matrix3<S>::Identity() + s * skew(u) + (S(1) - c) * (u * u.transpose());
}

// R(theta, u)ᵀ x without building the matrix (Rodrigues with -theta): what the accelerometer reads at theta
// when it read x at zero (eq. 16).
template <class S> Vector3<S> rotateBack(S theta, const Vector3<S>& u, const Vector3<S>& x) {
  const S c = std::cos(theta);
  const S s = std::sin(theta);
  return c * x - s * u.cross(x) + (S(1) - c) * u.dot(x) * u;
}

// Wraps to (-pi, pi].
template <class S> S wrapAngle(S a) {
  a = std::remainder(a, S(2) * pi<S>);
  if (a <= -pi<S>) a += S(2) * pi<S>;
  return a;
}

// §2.1: v_x >= 0, and v_y > 0 when v_x == 0 (and v_z > 0 when both are 0). Returns v unchanged or negated.
template <class S> Vector3<S> canonicalAxis(const Vector3<S>& v) {
  const bool flip = v.x() < S(0) || (v.x() == S(0) && (v.y() < S(0) || (v.y() == S(0) && v.z() < S(0))));
  return flip ? Vector3<S>(-v) : v;
}

// Component of x perpendicular to unit u.
template <class S> Vector3<S> perpendicularPart(const Vector3<S>& x, const Vector3<S>& u) {
  return x - u.dot(x) * u;
}

// The rotation theta about unit u that carries the accelerometer reading `from` to `to` under eq. 16
// (to = R(theta,u)ᵀ from), using only the parts perpendicular to u. Result in (-pi, pi].
template <class S> S angleAbout(const Vector3<S>& u, const Vector3<S>& from, const Vector3<S>& to) {
  const Vector3<S> f = perpendicularPart(from, u);
  const Vector3<S> g = perpendicularPart(to, u);
  // R(theta)ᵀ rotates readings by -theta about u, so g × f points along +u for positive theta.
  return std::atan2(u.dot(g.cross(f)), f.dot(g));
}

// Two unit vectors spanning the plane perpendicular to unit u (right-handed: e1 × e2 = u).
template <class S> void planeBasis(const Vector3<S>& u, Vector3<S>& e1, Vector3<S>& e2) {
  const Vector3<S> helper = std::abs(u.x()) < S(0.6) ? Vector3<S>::UnitX() : Vector3<S>::UnitY();
  e1 = perpendicularPart(helper, u).normalized();
  e2 = u.cross(e1);
}

// Angle between two axes regardless of sign, rad in [0, pi/2].
template <class S> S axisAngleBetween(const Vector3<S>& a, const Vector3<S>& b) {
  const S c = std::abs(a.normalized().dot(b.normalized()));
  const S s = a.normalized().cross(b.normalized()).norm();
  return std::atan2(s, c);
}

}  // namespace rams::core
