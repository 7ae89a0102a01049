// Zero-velocity detection (§3.1). Two detectors:
//  - PaperZeroVelocityDetector: eqs. 21-22 with Table 1 exactly (|a| band, local variance of |a|, duration).
//  - RobustZeroVelocityDetector: needs no calibrated accelerometer (with a 50 mg bias |a| moves with orientation
//    and leaves the 9.76-9.84 m/s² band): gyro rate after bias removal, local accelerometer variance, minimum
//    duration and hysteresis; it learns the gyro bias from its own stationary segments.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>

#include "rams/core/types.hpp"
#include "rams/core/window_statistics.hpp"

namespace rams::core {

template <class S> struct PaperZvdParams {
  S accel_magnitude_min = S(9.76);  // th_a_min, m/s² (Table 1: 9.76)
  S accel_magnitude_max = S(9.84);  // th_a_max, m/s² (Table 1: 9.84)
  S variance_threshold = S(0.001);  // th_zeta_a, m²/s⁴, on var(|a|) over the window (Table 1: 0.001)
  S window = S(0.01);               // t_w, s (Table 1: 0.01)
  S min_duration = S(0.01);         // th_t, s: both conditions must hold longer than this (Table 1: 0.01)
  // rad/s, on |mean ω_m| over t_w; 0 disables it (Table 1 exactly). §3.1 names ||ω_m|| = 0 as a stationarity
  // condition but Table 1 gives it no threshold; without it a turntable move with the sensor on the axis keeps
  // |a| = g and low variance and is never seen as motion. Default 2°/s (above a 0.7°/s raw bias plus noise).
  S gyro_threshold = degrees(S(2));
};

template <class S> class PaperZeroVelocityDetector {
 public:
  static constexpr int max_window = 64;
  // sample_rate: Hz, nominal; converts the window length into a sample count.
  explicit PaperZeroVelocityDetector(const PaperZvdParams<S>& p = {}, S sample_rate = S(1000))
      : params_(p), sample_rate_(sample_rate) {
    reset();
  }
  void reset() {
    window_.reset(static_cast<int>(std::lround(params_.window * sample_rate_)));
    gyro_.reset(window_.length());
    conditions_since_ = S(0);
    conditions_held_ = false;
    stationary_ = false;
  }
  // Returns the detection for this sample.
  bool update(const ImuSample<S>& s) {
    const S magnitude = s.accel.norm();
    window_.push(Eigen::Matrix<S, 1, 1>(magnitude));
    gyro_.push(s.gyro);
    // §3.1 decides over an epoch of N samples (ref. [20]); eq. 21 is applied to the epoch's mean |a|, which is
    // what keeps a 1 kHz, 50 µg/√Hz accelerometer (σ ≈ 0.016 m/s² per sample) inside the ±0.04 m/s² band.
    const S epoch_magnitude = window_.mean()(0);
    const bool band = epoch_magnitude > params_.accel_magnitude_min && epoch_magnitude < params_.accel_magnitude_max;
    const bool still = !(params_.gyro_threshold > S(0)) || gyro_.mean().norm() < params_.gyro_threshold;
    const bool quiet = window_.full() && window_.variance()(0) < params_.variance_threshold && still;
    if (band && quiet) {
      if (!conditions_held_) conditions_since_ = s.t;
      conditions_held_ = true;
      stationary_ = s.t - conditions_since_ > params_.min_duration;
    } else {
      conditions_held_ = false;
      stationary_ = false;
    }
    return stationary_;
  }
  bool stationary() const { return stationary_; }
  // See AngleEngine::rebaseTime.
  void rebaseTime(S offset) { conditions_since_ -= offset; }

 private:
  PaperZvdParams<S> params_;
  S sample_rate_;
  WindowStatistics<S, 1, max_window> window_;
  WindowStatistics<S, 3, max_window> gyro_;
  S conditions_since_{};
  bool conditions_held_ = false, stationary_ = false;
};

template <class S> struct RobustZvdParams {
  S window = S(0.05);                       // s, length of the local mean/variance window (default 0.05)
  S rate_threshold = degrees(S(0.5));       // rad/s, on |window mean of gyro - bias| to enter (default 0.5°/s)
  S single_sample_threshold = degrees(S(3));  // rad/s, on |gyro - bias| of one sample: leaves at once (3°/s)
  S accel_variance_threshold = S(3e-3);     // m²/s⁴, on the trace of the window accel covariance (default 3e-3)
  S hysteresis = S(1.5);                    // once stationary, window thresholds are this many times looser (1.5)
  S min_duration = S(0.05);                 // s, conditions must hold this long before stationary (default 0.05)
  S initial_bias_allowance = degrees(S(1.5));  // rad/s, added to rate thresholds until a bias is learned (1.5°/s)
  S bias_learn_duration = S(0.3);           // s, stationary time that makes the learned bias trusted (default 0.3)
  S bias_time_constant = S(5);              // s, averaging time of the learned gyro bias (default 5)
};

template <class S> class RobustZeroVelocityDetector {
 public:
  static constexpr int max_window = 128;
  // sample_rate: Hz, nominal; converts the window length into a sample count. bias_limit: rad/s, the gyro's
  // specified largest bias (SensorParams::gyro_bias_limit): a "stationary" window whose mean rate is beyond it
  // is a slow turn and teaches no bias.
  explicit RobustZeroVelocityDetector(const RobustZvdParams<S>& p = {}, S sample_rate = S(1000),
                                      S bias_limit = std::numeric_limits<S>::infinity())
      : params_(p), sample_rate_(sample_rate), bias_limit_(bias_limit) {
    reset();
  }
  void reset() {
    const int n = static_cast<int>(std::lround(params_.window * sample_rate_));
    accel_.reset(n);
    gyro_.reset(n);
    bias_.setZero();
    bias_weight_ = S(0);
    stationary_ = false;
    conditions_held_ = false;
    last_t_ = S(0);
    has_last_ = false;
  }
  // Forgets the windows and the stationary state but keeps the learned bias (after a gap in the samples).
  void restart() {
    accel_.reset(accel_.length());
    gyro_.reset(gyro_.length());
    stationary_ = false;
    conditions_held_ = false;
    has_last_ = false;
  }
  bool update(const ImuSample<S>& s) {
    const S dt = has_last_ ? std::clamp(s.t - last_t_, S(0), S(0.1)) : S(0);
    last_t_ = s.t;
    has_last_ = true;
    accel_.push(s.accel);
    gyro_.push(s.gyro);
    const S allowance = biasLearned() ? S(0) : params_.initial_bias_allowance;
    const S loosen = stationary_ ? params_.hysteresis : S(1);
    const bool sample_quiet = (s.gyro - bias_).norm() < params_.single_sample_threshold + allowance;
    const bool window_quiet = accel_.full() &&
                              (gyro_.mean() - bias_).norm() < params_.rate_threshold * loosen + allowance &&
                              accel_.variance().sum() < params_.accel_variance_threshold * loosen;
    if (sample_quiet && window_quiet) {
      if (!conditions_held_) conditions_since_ = s.t;
      conditions_held_ = true;
      stationary_ = stationary_ || s.t - conditions_since_ >= params_.min_duration;
    } else {
      conditions_held_ = false;
      stationary_ = false;
    }
    if (stationary_) learnBias(dt);
    return stationary_;
  }
  bool stationary() const { return stationary_; }
  // See AngleEngine::rebaseTime.
  void rebaseTime(S offset) {
    conditions_since_ -= offset;
    last_t_ -= offset;
  }
  bool biasLearned() const { return bias_weight_ >= params_.bias_learn_duration; }
  const Vector3<S>& gyroBias() const { return bias_; }
  // rad/s, mean gyro reading over the window (valid once windowFull()), and the window's length in samples.
  Vector3<S> windowRate() const { return gyro_.mean(); }
  bool windowFull() const { return gyro_.full(); }
  int windowLength() const { return gyro_.length(); }

 private:
  // Time-weighted average of the window mean, forgetting with bias_time_constant (tracks slow bias drift).
  void learnBias(S dt) {
    if (gyro_.mean().cwiseAbs().maxCoeff() > bias_limit_) return;
    bias_weight_ = std::min(bias_weight_ + dt, params_.bias_time_constant);
    if (bias_weight_ <= S(0)) return;
    bias_ += (dt / bias_weight_) * (gyro_.mean() - bias_);
  }

  RobustZvdParams<S> params_;
  S sample_rate_;
  S bias_limit_;
  WindowStatistics<S, 3, max_window> accel_, gyro_;
  Vector3<S> bias_;
  S bias_weight_{}, conditions_since_{}, last_t_{};
  bool stationary_ = false, conditions_held_ = false, has_last_ = false;
};

}  // namespace rams::core
