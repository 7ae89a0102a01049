#pragma once
// IMU on a hinged surface. World frame A: z up, specific force at rest (0, 0, g). The hinge axis in A is
// a_A = (cos γ, 0, sin γ) at elevation γ; the IMU frame B turns about it, so the axis in B is constant: v.
// Readings in B:
//   accel = R(θ,v)ᵀ f₀ + θ̈ (v × r) + θ̇² v × (v × r) + flutter   (f₀ = gravity reading at θ = 0, r = lever arm)
//   gyro  = θ̇ v
// then each triad gets scale error, bias (+ random walk), white noise, saturation and quantisation.
// No heap, no exceptions: compiles for the Cortex-M4F with Scalar = float.
#include <Eigen/Core>
#include <Eigen/Geometry>  // cross products
#include <cmath>
#include <cstdint>

#include "rams/core/types.hpp"
#include "rams/sim/motion_profile.hpp"
#include "rams/sim/mounting.hpp"
#include "rams/sim/random.hpp"
#include "rams/sim/sensor_error_model.hpp"

namespace rams::sim {

enum class Phase : uint8_t { calibrating, measuring };

template <class S>
struct SimSample {
  core::ImuSample<S> imu;       // what the sensors read (frame B)
  S theta_true = 0;             // rad, true angle about v (sign convention of §2.1), 0 = start of profile, unwrapped
  S rate_true = 0;              // rad/s, true dθ/dt
  bool stationary_true = true;  // the surface is not moving
  Phase phase = Phase::measuring;  // which part of the profile this sample belongs to
  uint16_t stop_index = 0;      // index of the stop being held or approached
};

// v turned to the paper's sign convention (§2.1); returns +1 if unchanged, -1 if flipped.
template <class S>
S signConvention(core::Vector3<S>& axis) {
  const bool flip = axis.x() < S(0) || (axis.x() == S(0) && axis.y() <= S(0));
  if (flip) axis = -axis;
  return flip ? S(-1) : S(1);
}

template <class S>
class ImuSimulator {
 public:
  using Vector = core::Vector3<S>;

  ImuSimulator(const Mounting& mounting, const SensorErrorModel& errors, const MotionProfile& profile, uint64_t seed,
               S sample_rate_hz = 1000)
      : profile_(profile), rate_hz_(sample_rate_hz), random_(seed) {
    const Eigen::Vector3d axis = mounting.axis_in_body.normalized();
    axis_ = axis.cast<S>();  // the physics turns about the given axis; only the reported angle follows §2.1
    Vector conventional = axis_;
    theta_sign_ = signConvention(conventional);
    gravity_at_zero_ = gravityAtZero(mounting, axis).template cast<S>();
    lever_arm_ = mounting.lever_arm.cast<S>();
    flutter_direction_ = flutterDirection(profile.flutter, axis).template cast<S>();
    flutter_amplitude_ = S(profile.flutter.amplitude);
    flutter_angular_frequency_ = S(2 * 3.14159265358979323846 * profile.flutter.frequency);
    accel_ = TriadState(errors.accel, random_, sample_rate_hz);
    gyro_ = TriadState(errors.gyro, random_, sample_rate_hz);
    if (profile_.count > 0) startHold(0);
  }

  // Next sample; false at the end of the profile (never when the profile loops).
  bool next(SimSample<S>& out) {
    if (profile_.count == 0) return false;
    while (segment_index_ >= segment_samples_) {
      if (!advanceSegment()) return false;
    }
    S theta = S(segment_from_);
    S rate = 0;
    S acceleration = 0;
    if (in_tail_) {
      tailMotion(S(segment_index_ + 1) / rate_hz_, theta, rate, acceleration);
    } else if (moving_) {
      // Minimum jerk: s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ over the move's duration T.
      const S duration = S(segment_samples_ + 1) / rate_hz_;
      const S tau = S(segment_index_ + 1) / S(segment_samples_ + 1);
      const S distance = S(segment_to_ - segment_from_);
      const S tau2 = tau * tau;
      const S position = tau2 * tau * (S(10) + tau * (S(-15) + S(6) * tau));
      const S velocity = S(30) * tau2 * (S(1) - tau) * (S(1) - tau);
      const S accel_shape = S(60) * tau * (S(1) - tau) * (S(1) - S(2) * tau);
      theta += distance * position;
      rate = distance * velocity / duration;
      acceleration = distance * accel_shape / (duration * duration);
    }
    const S t = S(sample_count_) / rate_hz_;

    Vector force = rotateBack(gravity_at_zero_, theta) + acceleration * axis_.cross(lever_arm_) +
                   rate * rate * axis_.cross(axis_.cross(lever_arm_));
    if (moving_ && flutter_amplitude_ != S(0)) {
      const S time_in_move = S(segment_index_ + 1) / rate_hz_;
      force += flutter_amplitude_ * std::sin(flutter_angular_frequency_ * time_in_move) * flutter_direction_;
    }
    const Vector angular_rate = rate * axis_;

    out.imu.t = t;
    out.imu.accel = accel_.measure(force, random_);
    out.imu.gyro = gyro_.measure(angular_rate, random_);
    out.theta_true = theta_sign_ * theta;
    out.rate_true = theta_sign_ * rate;
    out.stationary_true = !moving_;
    out.phase = profile_.stops[stop_].calibration ? Phase::calibrating : Phase::measuring;
    out.stop_index = static_cast<uint16_t>(stop_);
    ++segment_index_;
    ++sample_count_;
    return true;
  }

  // Axis in B with the §2.1 sign convention: what a perfect calibration finds.
  Vector axisTrue() const { return theta_sign_ * axis_; }
  // Gravity reading at θ = 0 (m/s², B), without sensor errors.
  const Vector& gravityAtZero() const { return gravity_at_zero_; }
  // Current accelerometer and gyroscope biases (constant part + random walk), m/s² and rad/s.
  const Vector& accelBias() const { return accel_.bias; }
  const Vector& gyroBias() const { return gyro_.bias; }

 private:
  // Per-triad sensor state: the seed draws the constant bias and scale signs once.
  struct TriadState {
    Vector bias = Vector::Zero();
    Vector scale = Vector::Ones();
    S noise_sigma = 0;
    S walk_sigma = 0;
    S resolution = 0;
    S range = 0;

    TriadState() = default;
    TriadState(const TriadErrorModel& model, NormalGenerator<S>& random, S rate_hz)
        : noise_sigma(S(model.noise_density) * std::sqrt(rate_hz / S(2))),
          walk_sigma(S(model.bias_random_walk) / std::sqrt(rate_hz)),
          resolution(S(model.resolution)),
          range(S(model.range)) {
      // The largest reading is a whole number of LSBs.
      if (resolution != S(0)) range = resolution * std::floor(range / resolution);
      for (int i = 0; i < 3; ++i) bias[i] = S(model.bias) * random.sign();
      for (int i = 0; i < 3; ++i) scale[i] = S(1) + S(model.scale_error) * random.sign();
    }

    Vector measure(const Vector& truth, NormalGenerator<S>& random) {
      Vector reading;
      for (int i = 0; i < 3; ++i) {
        if (walk_sigma != S(0)) bias[i] += walk_sigma * random.normal();
        S value = scale[i] * truth[i] + bias[i];
        if (noise_sigma != S(0)) value += noise_sigma * random.normal();
        if (range != S(0)) value = value > range ? range : (value < -range ? -range : value);
        if (resolution != S(0)) value = resolution * std::round(value / resolution);
        reading[i] = value;
      }
      return reading;
    }
  };

  // R(θ,v)ᵀ x by Rodrigues' formula (rotation by −θ about v).
  Vector rotateBack(const Vector& x, S theta) const {
    const S c = std::cos(theta);
    const S s = std::sin(theta);
    return c * x - s * axis_.cross(x) + (S(1) - c) * axis_.dot(x) * axis_;
  }

  // A unit vector perpendicular to the unit vector u, chosen deterministically (crossed with the basis
  // vector u is least aligned with).
  static Eigen::Vector3d perpendicular(const Eigen::Vector3d& u) {
    Eigen::Index least = 0;
    u.cwiseAbs().minCoeff(&least);
    return u.cross(Eigen::Vector3d::Unit(least)).normalized();
  }

  // R_AB0 maps B's basis (v, e, v×e) onto A's (a_A, horizontal, a_A×horizontal), then turns about a_A by the
  // initial angle; the gravity reading at θ = 0 is R_AB0ᵀ (0, 0, g).
  static Eigen::Vector3d gravityAtZero(const Mounting& mounting, const Eigen::Vector3d& axis) {
    const Eigen::Vector3d side_body = perpendicular(axis);
    const Eigen::Vector3d up_body = axis.cross(side_body);
    const double elevation = mounting.axis_elevation;
    const Eigen::Vector3d axis_world(std::cos(elevation), 0, std::sin(elevation));
    const Eigen::Vector3d side_world = Eigen::Vector3d::UnitY();
    const Eigen::Vector3d up_world = axis_world.cross(side_world);
    const Eigen::Vector3d gravity_world(0, 0, mounting.gravity);
    // Gravity in the axis-aligned coordinates, turned by −initial_angle about the axis (the surface turned by +).
    const double along = gravity_world.dot(axis_world);
    const double side = gravity_world.dot(side_world);
    const double up = gravity_world.dot(up_world);
    const double c = std::cos(mounting.initial_angle);
    const double s = std::sin(mounting.initial_angle);
    const double side_turned = c * side + s * up;
    const double up_turned = -s * side + c * up;
    return along * axis + side_turned * side_body + up_turned * up_body;
  }

  static Eigen::Vector3d flutterDirection(const Flutter& flutter, const Eigen::Vector3d& axis) {
    if (flutter.direction_in_body.squaredNorm() > 0) return flutter.direction_in_body.normalized();
    return perpendicular(axis);
  }

  void startHold(std::size_t stop) {
    stop_ = stop;
    moving_ = false;
    segment_from_ = segment_to_ = profile_.stops[stop].angle;
    segment_samples_ = samples(profile_.stops[stop].hold);
    segment_index_ = 0;
  }

  // Moves are N+1 sample periods long; the N samples strictly inside are "moving", the arrival sample
  // already belongs to the next hold.
  void startMove(std::size_t to) {
    const Stop& target = profile_.stops[to];
    segment_from_ = profile_.stops[stop_].angle;
    segment_to_ = target.angle;
    stop_ = to;
    const double distance = std::abs(segment_to_ - segment_from_);
    const double duration = target.rate > 0 ? 1.875 * distance / target.rate : 0;
    const uint32_t periods = samples(duration);
    moving_ = periods > 1;
    segment_samples_ = moving_ ? periods - 1 : 0;
    segment_index_ = 0;
  }

  bool advanceSegment() {
    if (in_tail_) return false;
    if (moving_) {
      startHold(stop_);
      return true;
    }
    std::size_t next_stop = stop_ + 1;
    if (next_stop >= profile_.count) {
      if (!profile_.loop) return startTail();
      next_stop = 0;
    }
    startMove(next_stop);
    if (!moving_) startHold(next_stop);
    return true;
  }

  // The continuous motion after the last hold (MotionProfile::tail); false when there is none.
  bool startTail() {
    if (profile_.tail.kind == TailKind::none || profile_.tail.duration <= 0) return false;
    in_tail_ = true;
    moving_ = true;
    segment_from_ = segment_to_ = profile_.stops[stop_].angle;
    segment_samples_ = samples(profile_.tail.duration);
    segment_index_ = 0;
    return segment_samples_ > 0;
  }

  // θ, θ̇, θ̈ of the tail at time t (s) since it started; theta holds the last stop's angle on entry.
  void tailMotion(S t, S& theta, S& rate, S& acceleration) const {
    const Tail& tail = profile_.tail;
    constexpr S two_pi = S(2 * 3.14159265358979323846);
    if (tail.kind == TailKind::chirp) {
      const S k = S((tail.f1 - tail.f0) / tail.duration);
      const S phase = two_pi * (S(tail.f0) * t + S(0.5) * k * t * t);
      const S phase_rate = two_pi * (S(tail.f0) + k * t);
      const S phase_acceleration = two_pi * k;
      S e = 1, de = 0, dde = 0;  // minimum-jerk envelope and its derivatives
      const S ramp = S(tail.ramp);
      if (ramp > S(0) && t < ramp) {
        const S tau = t / ramp;
        const S tau2 = tau * tau;
        e = tau2 * tau * (S(10) + tau * (S(-15) + S(6) * tau));
        de = S(30) * tau2 * (S(1) - tau) * (S(1) - tau) / ramp;
        dde = S(60) * tau * (S(1) - tau) * (S(1) - S(2) * tau) / (ramp * ramp);
      }
      const S a = S(tail.amplitude), sn = std::sin(phase), cs = std::cos(phase);
      theta += a * e * sn;
      rate = a * (de * sn + e * phase_rate * cs);
      acceleration = a * (dde * sn + S(2) * de * phase_rate * cs + e * phase_acceleration * cs -
                          e * phase_rate * phase_rate * sn);
    } else {
      const S release = theta;
      const S w = two_pi * S(tail.f0);
      const S d = S(1) / S(tail.decay);
      const S envelope = std::exp(-d * t);
      theta = release * envelope * (std::cos(w * t) + d / w * std::sin(w * t));
      rate = -release * (w * w + d * d) / w * envelope * std::sin(w * t);
      acceleration = S(-2) * d * rate - (w * w + d * d) * theta;
    }
  }

  uint32_t samples(double seconds) const {
    const double count = seconds * static_cast<double>(rate_hz_) + 0.5;
    return count > 0 ? static_cast<uint32_t>(count) : 0;
  }

  MotionProfile profile_;
  S rate_hz_;
  NormalGenerator<S> random_;
  Vector axis_ = Vector::UnitX();
  S theta_sign_ = 1;
  Vector gravity_at_zero_ = Vector::Zero();
  Vector lever_arm_ = Vector::Zero();
  Vector flutter_direction_ = Vector::Zero();
  S flutter_amplitude_ = 0;
  S flutter_angular_frequency_ = 0;
  TriadState accel_;
  TriadState gyro_;
  std::size_t stop_ = 0;
  bool moving_ = false;
  bool in_tail_ = false;
  double segment_from_ = 0;
  double segment_to_ = 0;
  uint32_t segment_samples_ = 0;
  uint32_t segment_index_ = 0;
  uint64_t sample_count_ = 0;
};

}  // namespace rams::sim
