// Accelerometer-only baseline of ref. [16] (Cao et al. 2017), the comparator of the paper: the angle from the
// components of gravity perpendicular to the axis, theta = atan2(v·(g⊥ × g₀⊥), g₀⊥·g⊥).
// Orientation: eq. 16 has a = R(θ,v)ᵀ ā₀, i.e. the reading turns by -θ about v, so g⊥ × g₀⊥ (not g₀⊥ × g⊥)
// points along +v for positive θ; this keeps the paper's sign convention (positive right-handed about v).
#pragma once

#include "rams/core/rotation.hpp"

namespace rams::core {

// v: unit axis; zero_accel: ā₀, the reading at theta = 0; accel: the current reading. Returns rad in (-pi, pi].
template <class S> S caoAngle(const Vector3<S>& v, const Vector3<S>& zero_accel, const Vector3<S>& accel) {
  return angleAbout<S>(v, zero_accel, accel);
}

}  // namespace rams::core
