// Calibration decision: from captured stationary positions (and the gyroscope during the moves) to an accepted
// axis, or a rejection with a reason (Algorithm A1 and beyond).
#pragma once

#include <algorithm>
#include <cmath>

#include "rams/core/axis_fit.hpp"

namespace rams::core {

template <class S> struct CalibrationParams {
  uint8_t positions_needed = 3;        // stops that end an online calibration; 0 = only finishCalibration() (3)
  S min_position_duration = S(0.5);    // s, shorter stationary segments are not positions (default 0.5)
  S min_separation = degrees(S(10));   // rad, three stops must be pairwise this far apart about the axis (10°)
  S max_axis_sigma = degrees(S(0.2));  // rad, predicted axis error above this rejects as too close (0.2°)
  S warn_elevation = degrees(S(60));   // rad, axis elevation above which a warning is raised (§6: 60°)
  S reject_elevation = degrees(S(80)); // rad, above this the gravity axis is rejected (gyro fallback may apply)
  S max_plane_residual = S(0.03);      // m/s², RMS off-plane distance of >3 positions that rejects (0.03)
  bool fit_centre = true;              // improved: fit the gravity-circle centre (accelerometer bias) (true)
  S centre_prior_sigma = S(0.1) * standard_gravity<S>;  // m/s², prior 1-sigma of the accel bias in-plane (0.1 g)
  S gyro_min_rate = degrees(S(2));     // rad/s, slower samples do not feed the gyro axis (default 2°/s)
  S gyro_min_rotation = degrees(S(10));  // rad, total rotation needed before the gyro axis is used (10°)
  S gyro_tolerance = degrees(S(3));    // rad, gyro vs gravity axis beyond this rejects (default 3°)
  bool gyro_fallback = true;           // improved: use the gyro axis when gravity cannot give one (true)
  bool online_refinement = true;       // improved: refit axis and centre at every new stop while measuring (true)
  S merge_separation = degrees(S(1));  // rad, online: a stop this close to a known one is merged into it (1°)
  S slip_gyro_tolerance = degrees(S(5));  // rad, a move whose gyro axis is this far off v flags slip (5°)
  S slip_height_tolerance = S(0.05);   // m/s², stop off the calibrated gravity plane by this flags slip (0.05)
  S weak_spread = degrees(S(20));      // rad, stops spanning less than this make a weak result (20°)
  S weak_axis_sigma = degrees(S(0.1)); // rad, predicted axis 1-sigma above this makes a weak result (0.1°)
  // true: an accepted fit waits as a proposal (AngleEngine::acceptProposal / discardProposal) while θ is still
  // measured with the previous axis and zero (the device); false: it is used at once (offline replay, tests).
  bool hold_for_acceptance = false;
};

inline constexpr int max_positions = 80;
template <class S> using Positions = PositionSet<S, max_positions>;

// The default sign of a new axis, well conditioned for any axis direction (a rule on the components of v,
// like §2.1's v_x >= 0, picks the sign by noise wherever that component is near 0): θ is positive in the
// direction of the calibration's first move, i.e. the first stop at least half min_separation away from the
// first one is at a positive angle. Without such a stop, v is returned unchanged.
template <class S>
Vector3<S> orientByFirstMove(const Vector3<S>& v, const Positions<S>& positions, const Vector3<S>& centre,
                             S min_separation) {
  for (int i = 1; i < positions.count; ++i) {
    const S a = angleAbout<S>(v, positions.items[0].accel - centre,
                              positions.items[static_cast<std::size_t>(i)].accel - centre);
    if (std::abs(a) >= S(0.5) * min_separation) return a < S(0) ? Vector3<S>(-v) : v;
  }
  return v;
}

// exact_three: paper mode, eq. 23 on exactly the first three positions; otherwise the least-squares plane.
// sample_sigma: m/s², per-sample accelerometer noise; short_segments: stationary segments too short to count.
template <class S>
CalibrationResult<S> evaluateCalibration(const Positions<S>& positions, const GyroAxisAccumulator<S>& gyro,
                                         const CalibrationParams<S>& p, S sample_sigma, int short_segments,
                                         bool exact_three) {
  CalibrationResult<S> result;
  result.required_separation = p.min_separation;
  const bool gyro_usable = gyro.rotation() >= p.gyro_min_rotation;
  Vector3<S> mean_accel = Vector3<S>::Zero();
  S weight = S(0);
  for (int i = 0; i < positions.count; ++i) {
    mean_accel += positions.items[static_cast<std::size_t>(i)].samples * positions.items[static_cast<std::size_t>(i)].accel;
    weight += positions.items[static_cast<std::size_t>(i)].samples;
  }
  if (weight > S(0)) mean_accel /= weight;
  const auto elevationOf = [&](const Vector3<S>& v) {
    const S n = mean_accel.norm();
    return n > S(0) ? std::asin(std::min(S(1), std::abs(v.dot(mean_accel)) / n)) : S(0);
  };
  const auto fallback = [&](CalibrationRejection reason) {
    if (!(p.gyro_fallback && gyro_usable && positions.count >= 1)) {
      result.accepted = false;
      result.reason = reason;
      return result;
    }
    result.accepted = true;
    result.reason = CalibrationRejection::none;
    result.axis.v = exact_three ? gyro.axis() : gyro.axisAlongFirstMove();
    result.axis.centre.setZero();
    result.axis.from_gyro = true;
    result.axis.centre_estimated = false;
    result.axis.elevation = elevationOf(result.axis.v);
    result.axis.gyro_axis_angle = S(0);
    result.axis.axis_sigma = degrees(S(1));  // not predicted: gyro misalignment dominates, assume 1°
    result.axis.positions_used = static_cast<uint8_t>(positions.count);
    result.warnings |= warning_gyro_axis_used;
    if (result.axis.elevation > p.warn_elevation) result.warnings |= warning_axis_steep;
    return result;
  };

  if (positions.count < 3)
    return fallback(short_segments > 0 ? CalibrationRejection::too_few_stationary_samples
                                       : CalibrationRejection::too_few_positions);
  // Stops whose gravity readings are closer than the chord min_separation spans on the smallest circle we
  // accept (axis at reject_elevation) cannot give a plane: say "too close" before the fit invents a steep axis.
  S widest_chord = S(0);
  for (int i = 0; i < positions.count; ++i)
    for (int j = i + 1; j < positions.count; ++j)
      widest_chord = std::max(widest_chord, (positions.items[static_cast<std::size_t>(i)].accel -
                                             positions.items[static_cast<std::size_t>(j)].accel).norm());
  const S smallest_chord =
      S(2) * mean_accel.norm() * std::cos(p.reject_elevation) * std::sin(S(0.5) * p.min_separation);
  if (widest_chord < smallest_chord) return fallback(CalibrationRejection::positions_too_close);
  PlaneFit<S> plane = fitPlane(positions, sample_sigma);
  if (!plane.valid) return fallback(CalibrationRejection::positions_too_close);
  if (exact_three) {
    plane.normal = axisFromThreePositions<S>(positions.items[0].accel, positions.items[1].accel, positions.items[2].accel);
    if (plane.normal.isZero()) return fallback(CalibrationRejection::positions_too_close);
  }
  AxisEstimate<S>& axis = result.axis;
  axis.v = plane.normal;
  if (!exact_three) axis.v = orientByFirstMove(axis.v, positions, Vector3<S>(axis.v.dot(mean_accel) * axis.v),
                                               p.min_separation);
  axis.plane_residual = plane.residual_rms;
  axis.axis_sigma = plane.axis_sigma;
  axis.positions_used = static_cast<uint8_t>(positions.count);
  axis.elevation = elevationOf(axis.v);
  // Steepness first: near a vertical axis the positions also look "too close", but this is the real cause.
  if (axis.elevation > p.reject_elevation) return fallback(CalibrationRejection::axis_too_steep);
  if (axis.elevation > p.warn_elevation) result.warnings |= warning_axis_steep;
  if (p.fit_centre) {
    const CircleFit<S> circle = fitCircleCentre(positions, axis.v, sample_sigma, p.centre_prior_sigma);
    if (circle.valid) {
      axis.centre = circle.centre;
      axis.centre_sigma = circle.centre_sigma;
      axis.centre_estimated = true;
      if (circle.centre_sigma > S(0.5) * p.centre_prior_sigma) result.warnings |= warning_centre_poor;
    }
  }
  // Rotation between stops, measured about the fitted axis: at least three stops pairwise min_separation apart.
  const Vector3<S> centre = axis.centre_estimated ? axis.centre : Vector3<S>(axis.v.dot(mean_accel) * axis.v);
  S min_pairwise{};
  axis.spread = positionSpread(positions, axis.v, centre, min_pairwise);
  std::array<S, max_positions> angles{};
  for (int i = 0; i < positions.count; ++i)
    angles[static_cast<std::size_t>(i)] =
        angleAbout<S>(axis.v, positions.items[0].accel - centre, positions.items[static_cast<std::size_t>(i)].accel - centre);
  std::sort(angles.begin(), angles.begin() + positions.count);
  int distinct = 1;
  S last = angles[0];
  for (int i = 1; i < positions.count; ++i) {
    if (angles[static_cast<std::size_t>(i)] - last >= p.min_separation) {
      ++distinct;
      last = angles[static_cast<std::size_t>(i)];
    }
  }
  if (positions.count > distinct) result.warnings |= warning_positions_merged;
  if (distinct < 3 || plane.axis_sigma > p.max_axis_sigma) return fallback(CalibrationRejection::positions_too_close);
  if (axis.spread < p.weak_spread) result.warnings |= warning_spread_small;
  if (axis.axis_sigma > p.weak_axis_sigma) result.warnings |= warning_axis_uncertain;
  if (positions.count > 3 && plane.residual_rms > p.max_plane_residual) {
    result.reason = CalibrationRejection::inconsistent_positions;
    return result;
  }
  if (gyro_usable) {
    axis.gyro_axis_angle = axisAngleBetween<S>(gyro.axis(), axis.v);
    if (axis.gyro_axis_angle > p.gyro_tolerance) {
      result.reason = CalibrationRejection::gyro_disagrees;
      return result;
    }
  } else {
    result.warnings |= warning_gyro_unchecked;
  }
  result.accepted = true;
  result.reason = CalibrationRejection::none;
  return result;
}

}  // namespace rams::core
