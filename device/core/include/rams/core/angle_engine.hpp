// The angle engine: samples in, one angle estimate per sample out (no I/O, no heap).
//   ZVD -> calibration (positions, axis) -> switching EKF (paper / improved) or the accelerometer-only baseline.
// Over 400 lines: one class over one state struct (saved and restored whole); the estimator pieces it drives
// live in their own headers (zero_velocity, calibration, axis_fit, angle_ekf), what remains here is how they hand
// over to each other (stops, zero, proposal, refits, steps), which reads best in one place.
#pragma once

#include <array>
#include <cmath>
#include <new>

#include "rams/core/angle_ekf.hpp"
#include "rams/core/calibration.hpp"
#include "rams/core/cao_baseline.hpp"
#include "rams/core/lever_model.hpp"
#include "rams/core/onset_rollback.hpp"
#include "rams/core/rotation.hpp"
#include "rams/core/types.hpp"
#include "rams/core/zero_velocity.hpp"

namespace rams::core {

template <class S> struct SensorParams {
  S sample_rate = S(1000);  // Hz, nominal rate; converts windows given in seconds into samples (1000)
  // One-sided white-noise densities as in datasheets; per-sample sigma = density * sqrt(rate / 2).
  S accel_noise_density = S(22.5e-6) * standard_gravity<S>;  // m/s²/√Hz (ADXL355: 22.5 µg/√Hz)
  S gyro_noise_density = degrees(S(0.014));                  // rad/s/√Hz (BMI088: 0.014 °/s/√Hz)
  S gyro_bias_walk = degrees(S(0.005));                      // rad/s/√s, gyro bias random walk (0.005 °/s/√s)
  // m/s²/√s, accelerometer bias random walk (1 µg/√s: the ADXL355 datasheet gives none; its offset drift over
  // temperature is far larger, so this is the floor of a settled sensor). A drift common to a whole stop, which
  // no averaging removes: it is in sigma as it grows from the zero's time (AngleEngine::accelWalkVariance).
  S accel_bias_walk = S(1e-6) * standard_gravity<S>;
  S accel_range = S(8) * standard_gravity<S>;                // m/s², a channel at this magnitude is saturated (8 g)
  S gyro_range = degrees(S(2000));                           // rad/s, likewise (2000 °/s)
  // rad/s, the largest gyro bias the sensor can have: a stop whose mean rate is beyond it is a slow turn, not a
  // bias (BMI088 zero-rate offset ±1 °/s in its datasheet, with margin for temperature and ageing: 1.5 °/s)
  S gyro_bias_limit = degrees(S(1.5));
};

template <class S> struct EkfParams {
  S initial_bias_sigma = degrees(S(1));  // rad/s, 1-sigma of the gyro bias when the filter starts (1 °/s)
  S motion_accel_sigma = S(2);           // m/s², paper mode: accelerometer noise V while moving (2)
  S max_time_step = S(0.05);             // s, longer steps are gaps: integration clipped, sigma inflated (0.05)
  S gap_rate_sigma = degrees(S(30));     // rad/s, angle uncertainty growth rate over a gap (30 °/s)
  S gap_restart_sigma = degrees(S(30));  // rad, improved: a gap losing more than this restarts at the next stop (30°)
  bool keep_trace = false;               // keep AngleEngineState::trace for a smoother (host replay) (false)
};

template <class S> struct ImprovedParams {
  bool zero_rate_update = true;   // full 3-axis gyro bias update while stationary (true)
  S zero_rate_delay = S(0.25);    // s, ZARU uses samples this old, so a motion onset the ZVD sees late is left out
  S zero_rate_settle = S(0.2);    // s, nor the first samples of a stop (the slow tail of a long move looks still),
                                  //   which the stop's means leave out as well (AngleEngine::settledSegment)
  bool trapezoidal_rate = true;   // integrate the mean of consecutive gyro samples (true)
  S model_gate = S(0.05);         // m/s², stationary reading this far off the gravity circle is not used (0.05)
  S onset_lag = S(0.4);           // s, at the end of a stop its updates of this long are undone (onset_rollback.hpp;
                                  //   the detector sees a slow min-jerk onset up to ~0.3 s late); 0 = off (0.4)
  S snapshot_interval = S(0.025); // s, filter snapshots for the rollback this often while stationary (0.025)
  // sigmas; at a stop, the detector's window mean of the rate along the axis, less the filter's bias, beyond this
  // many of its sigmas is a slow onset (or the arriving move's tail) the detector's rate threshold does not see
  // yet: its tangential acceleration α r is in the accelerometer. The stop's last onset_lag of updates is undone
  // at once (as at the stop's end) and its accelerometer updates are refused while it lasts; 0 = off (5)
  S onset_rate_sigmas = S(5);
  S onset_rate_lag = S(0.15);     // s, what the rollback undoes when that test fires. It fires ~0.19 s into the
                                  //   slowest onset of the bench (180° at 40 °/s peak): α r grows linearly from the
                                  //   onset, its pull on θ with the time squared, so the last 0.15 s hold ~95 % of
                                  //   it, and the stop's good updates before them stay (0.15)
  S innovation_gate = S(4);       // sigmas; a stationary update whose innovation is beyond this is refused (4)
  S reanchor_after = S(0.25);     // s, accelerometer updates refused this long at one stop: sigma was wrong, the
                                  //   angle is taken from the accelerometer again (step_detected shows it) (0.25)
  // accelerometer updates refused this many times in a row in a stop's first zero_rate_settle: the arriving move's
  // tail bent the stop's first updates (α r), which are undone at once (onset_rolled_back; a noise outlier
  // comes alone); 0 = off (3)
  int arrival_refusals = 3;
  // The accelerometer while moving: gravity plus the hinge's lever-arm terms, r learnt online (lever_model.hpp).
  bool moving_accel_update = true;  // (true)
  S rate_slope_window = S(0.01);    // s, half-width of the centred window dω/dt is the slope over (0.01)
  S lever_sigma = S(0.5);           // m, 1-sigma of each lever-arm coordinate before it is learnt (0.5)
  S lever_walk = S(1e-4);           // m/√s, drift of the lever arm allowed (an axis refit, a flexing clamp) (1e-4)
  S motion_model_sigma = S(0.02);   // m/s², floor of what the hinge model leaves out while moving (0.02)
  // s, a moving update this often (0.01). At about rate_slope_window, one update's "before" window is mostly the
  // last one's "after" window: the filter carries that window's mean-rate noise as a state (u, lever_model.hpp),
  // its share of shared samples and its variance (measured gyro noise over the window) taken from the window
  // itself, so no parameter sets it, whatever this interval
  S motion_interval = S(0.01);
  // the largest |correlation| of moving updates' innovations at lag 1 and 2 that changes their excess noise's
  // long-run variance (longRunRatio); 0 = white (0.95)
  S motion_max_anticorrelation = S(0.95);
  S motion_gate = S(16);            // chi-square (2 degrees of freedom) beyond which a moving update is refused (16)
  S noise_time = S(1);              // s, time constant of the sensor noise measured at stops: the filter uses it
                                    //   where it exceeds SensorParams' densities (another sensor, vibration) (1)
  S motion_noise_time = S(0.5);     // s, time constant of the moving update's excess noise, estimated from its
                                    //   innovations (flutter, vibration: what the model leaves out) (0.5)
};

template <class S> struct AngleEngineParams {
  EstimatorMode mode = EstimatorMode::improved;
  S step_sigmas = S(5);  // a stationary sample-to-sample change above this many sigma sets step_detected (5)
  SensorParams<S> sensor{};
  PaperZvdParams<S> paper_zvd{};     // used in paper mode
  RobustZvdParams<S> robust_zvd{};   // used in improved and cao modes
  CalibrationParams<S> calibration{};
  EkfParams<S> ekf{};
  ImprovedParams<S> improved{};
};

template <class S> struct AngleOutput {
  S theta{};            // rad, wrapped to (-pi, pi]
  S theta_unwrapped{};  // rad, total since zero
  S sigma{};            // rad, 1-sigma of theta; pi when there is no angle (no axis, or awaiting_stop)
  bool stationary = false;  // ZVD result for this sample
  S bias_along_axis{};  // rad/s, gyro bias component along v
  uint16_t status = 0;  // AngleStatus bits
  UpdateRefusal refusal = UpdateRefusal::none;  // why an update was refused (accel_refused, zero_rate_refused)
};

// The zero reference ā₀ (tare): what a device keeps with its axis so θ reads the same after a reboot.
template <class S> struct ZeroReference {
  Vector3<S> accel = Vector3<S>::Zero();  // m/s², mean specific force in B at θ = 0 (ā₀), default 0
  bool valid = false;                      // true once a zero is set and final (its stop has ended), default false
};

// Everything that changes while the engine runs; copy it to save, setState() to restore (VQF style).
template <class S> struct AngleEngineState {
  static constexpr int delay_capacity = 256;
  PaperZeroVelocityDetector<S> paper_zvd;
  RobustZeroVelocityDetector<S> robust_zvd;
  AngleEkf<S> ekf;
  bool ekf_running = false;
  // Axis and calibration.
  AxisEstimate<S> axis{};
  bool axis_valid = false;
  bool calibrating = false;
  bool proposal_pending = false;  // result holds an axis waiting for acceptProposal() (hold_for_acceptance)
  int short_segments = 0;
  CalibrationResult<S> result{};
  Positions<S> positions{};              // stops of the axis in use (online refinement)
  Positions<S> calibration_positions{};  // stops of the calibration running or proposed
  Vector3<S> previous_axis = Vector3<S>::Zero();  // axis in use when the calibration started (0: none)
  bool after_last_position = false;  // no stop since the calibration's last one: rate_integral hands over
  GyroAxisAccumulator<S> calibration_gyro{}, motion_gyro{};
  // Zero reference ā₀.
  Vector3<S> zero_accel = Vector3<S>::Zero();
  bool zero_set = false, zero_capturing = false, zero_pending = false;
  S zero_time{};  // s, when ā₀ was read: the accelerometer bias walk since then is in sigma
  // Current stationary segment.
  bool was_stationary = false;
  Vector3<S> segment_reference = Vector3<S>::Zero();  // first reading, sums are relative to it (float precision)
  SegmentSums<S> segment{};
  SegmentHistory<S> segment_history{};  // improved mode: the stop's sums without its last onset_lag
  SegmentSums<S> segment_head{};        // improved mode: the stop's first zero_rate_settle (settledSegment)
  bool segment_head_set = false;
  S segment_start{};
  Vector3<S> rate_integral = Vector3<S>::Zero();  // ∫(ω - b)dt since the segment started (calibration handover)
  Vector3<S> bias_hint = Vector3<S>::Zero();      // gyro mean of the last stationary segment
  bool has_bias_hint = false;
  // Time and delayed zero-rate samples.
  bool has_last = false;
  S last_t{};
  Vector3<S> last_gyro = Vector3<S>::Zero();
  std::array<Vector3<S>, delay_capacity> gyro_delay{};
  int delay_head = 0, stationary_run = 0;
  // Onset rollback and innovation gating (improved mode).
  OnsetRollback<S> rollback{};    // cleared whenever the filter is reset or re-referenced
  S refused_time{};                // s, accelerometer updates refused in a row at this stop
  bool onset_suspected = false;    // the rate along the axis is beyond its noise at this stop (onsetSuspected)
  bool arrival_rolled_back = false;  // this stop's early updates were undone once (the arriving move's tail)
  int arrival_refusals = 0;          // accelerometer refusals in a row early in this stop
  bool start_at_next = false;      // startAtNextSample()
  bool started_here = false;       // the filter started at this sample (startHere)
  // Accelerometer-only baseline unwrapping.
  S cao_previous{};
  int32_t cao_turns = 0;
  bool slip = false;
  // Step watch: a reference change (zero, refit, acceptance) since the last output explains a step.
  bool reference_changed = false;
  uint32_t steps = 0;  // step_detected samples since the engine started
  S last_step{};       // rad, size of the last one
  // Accelerometer while moving (improved mode).
  LeverWindow<S> lever_window{};  // cleared whenever the filter is reset or a gap breaks the samples
  S motion_noise{};               // (m/s²)², excess variance of the moving update's innovations
  S motion_wait{};                // s, since the last moving update
  // (m/s²)², running mean of the moving updates' squared innovations and of their products with the previous
  // update's (lag 1) and the one before (lag 2), both directions summed: how much of the excess noise cancels
  // between updates (movingUpdate)
  S motion_power{}, motion_lag{}, motion_lag2{};
  // m/s², the last two updates' innovations (tangential, radial), clipped at the gate
  S motion_previous[2]{}, motion_previous2[2]{};
  int motion_consecutive = 0;  // how many of those two are of this run of motion (0..2)
  // s, times of the oldest and newest "after" sample of the last applied moving update (rateNoiseCarry; none:
  // first > last), and how u becomes its "after" window's noise at the next sample (lever_model.hpp)
  S motion_after_first = S(1), motion_after_last = S(0);
  RateNoiseTransition<S> rate_noise_next{};
  bool rate_noise_pending = false;
  // Sensor noise measured at stops (improved mode): per-sample variance from consecutive differences, as a
  // ratio to SensorParams' figure (at least 1).
  S accel_noise_ratio = S(1), gyro_noise_ratio = S(1);
  // Gyro bias random walk beyond SensorParams' (improved mode): (rad/s)²/s, from each stop's zero-rate samples
  // against the bias the filter brought into the stop (stopBiasInnovation), with its evidence (Σ of walk
  // variance shown, (rad/s)², over Σ of time, s; both start as the datasheet's walk over walk_prior_time).
  S bias_walk_excess{};
  S walk_evidence{}, walk_time{};
  Vector3<S> stop_bias_prior = Vector3<S>::Zero();  // rad/s, filter bias at the stop's first zero-rate sample
  S stop_bias_variance{};                           // (rad/s)², its variance (mean of the three)
  Vector3<S> stop_rate_sum = Vector3<S>::Zero();    // rad/s, sum of the stop's zero-rate samples
  int32_t stop_rate_count = 0;
  S stop_rate_start{};                              // s, time of the stop's first zero-rate sample
  S last_bias_stop{};                               // s, when the last such stop ended
  bool has_bias_stop = false;
  Vector3<S> last_accel = Vector3<S>::Zero();
  // What a smoother needs of the forward pass (EkfParams::keep_trace): this sample's prediction, the filter's
  // clock, and where the prediction came from. The filtered state is `ekf` after update().
  struct Trace {
    bool filtered = false;        // the filter ran at this sample (predicted and, where it could, updated)
    AngleEkf<S> predicted{};      // after this sample's prediction (and gap inflation), before its updates
    S clock{};                    // s, Σ of predicted steps since the engine started (transition times)
    S increment{};                // rad, vᵀ rate dt integrated by this sample's prediction
    uint32_t chain = 0;           // incremented whenever the filter is reset: a new chain has no predecessor
    bool rolled_back = false;     // predicted from the snapshot taken at rolled_back_from, not the last sample
    S rolled_back_from{};         // s, sample time of that snapshot (its prediction, not its updates, was kept)
    // u's row of the transition into this sample's prediction (the other rows are AngleEkf::transition's): a moving
    // update's u := β u + e, the last one's u := D (z - H x) + ... (lever_model.hpp); the unit row elsewhere
    typename AngleEkf<S>::Vector rate_noise_row = AngleEkf<S>::Vector::Unit(AngleEkf<S>::rate_noise_index);
  } trace{};
  AngleOutput<S> output{};
};

template <class S> class AngleEngine {
 public:
  explicit AngleEngine(const AngleEngineParams<S>& params = {}) : params_(params) { resetState(); }

  const AngleEngineParams<S>& params() const { return params_; }
  const AngleEngineState<S>& state() const { return state_; }
  void setState(const AngleEngineState<S>& s) { state_ = s; }

  // Host tools (ramsctl replay): the sample just given to update() carried a specific force filled in between
  // readings (a logger's held row, a filled gap), not one read: no moving update is centred on it (its lever
  // terms and vibration are the interpolation's, not the sensor's). Unused on the device, so it costs no flash.
  void accelNotRead() { state_.lever_window.dropNewestAccel(); }

  // Known axis (stored calibration, or --axis). Ends a running calibration. A zero centre means the paper model;
  // axis_sigma / centre_sigma tell online refinement how much better a refit must be to replace it
  // (0 = exact, never replaced).
  void setAxis(const AxisEstimate<S>& axis) {
    state_.start_at_next = false;
    state_.calibrating = false;
    state_.proposal_pending = false;
    state_.positions.clear();
    state_.slip = false;
    acceptAxis(axis);
    state_.ekf_running = false;
    state_.zero_set = false;
    state_.zero_capturing = false;
  }

  // Algorithm A1 and beyond: capture stationary positions until positions_needed, or until finishCalibration().
  // With hold_for_acceptance the axis and zero in use stay in use (θ keeps being measured) until
  // acceptProposal(); otherwise measurement stops until the new axis is found. A proposal still waiting is
  // discarded.
  void startCalibration() {
    AngleEngineState<S>& st = state_;
    st.previous_axis = st.axis_valid ? st.axis.v : Vector3<S>::Zero();
    st.calibrating = true;
    st.proposal_pending = false;
    if (!params_.calibration.hold_for_acceptance) {
      st.axis_valid = false;
      st.ekf_running = false;
      st.zero_set = false;
      st.zero_capturing = false;
      st.slip = false;
    }
    st.short_segments = 0;
    st.calibration_positions.clear();
    st.calibration_gyro.reset();
    st.result = CalibrationResult<S>{};
  }
  void cancelCalibration() {
    if (!state_.calibrating) return;
    state_.calibrating = false;
    state_.result = CalibrationResult<S>{};
    state_.result.reason = CalibrationRejection::cancelled;
  }
  bool proposalPending() const { return state_.proposal_pending; }

  // Puts the proposed axis (calibrationResult()) into use. reset_zero, or no zero before: θ = 0 at the first
  // calibration stop; otherwise the existing zero ā₀ stays, so a position reads as before (up to the axis
  // change). Returns false when nothing is proposed.
  bool acceptProposal(bool reset_zero, bool& zero_moved) {
    AngleEngineState<S>& st = state_;
    if (!st.proposal_pending) return false;
    st.proposal_pending = false;
    // A zero being captured at this stop, or waiting for the next one, goes on as it would have.
    const bool keep_zero = st.zero_set && !reset_zero;
    acceptAxis(st.result.axis);
    st.positions = st.calibration_positions;
    st.slip = false;
    if (!keep_zero) {
      st.zero_accel = st.calibration_positions.items[0].accel;
      st.zero_time = st.last_t;  // a few seconds late (the first calibration stop's time is not kept)
      st.zero_capturing = false;
    }
    st.zero_set = true;
    zero_moved = !keep_zero;
    const Vector3<S> c = modelCentre();
    for (int i = 0; i < st.positions.count; ++i) {
      PositionMean<S>& q = st.positions.items[static_cast<std::size_t>(i)];
      q.theta = angleAbout<S>(st.axis.v, st.zero_accel - c, q.accel - c);
    }
    st.cao_previous = S(0);
    st.cao_turns = 0;
    st.reference_changed = true;
    // Stationary now: the filter goes on from the angle the new axis gives this stop. Moving on from the last
    // calibration stop: from that stop's angle plus the rotation since (as an immediate acceptance would).
    // Moving after another stop: it waits for the next one (awaiting_stop) rather than guess.
    const S n = std::max(st.segment.samples, S(1));
    const bool from_stop = st.was_stationary && st.segment.samples >= S(1);
    if (from_stop || (!st.was_stationary && st.after_last_position)) {
      S theta{};
      if (from_stop) {
        theta = angleAbout<S>(st.axis.v, st.zero_accel - c, segmentMean() - c);
      } else {
        const PositionMean<S>& last = st.positions.items[static_cast<std::size_t>(st.positions.count - 1)];
        theta = angleAbout<S>(st.axis.v, st.zero_accel - c, last.accel - c) +
                st.axis.v.dot(st.rate_integral - st.segment.integral / n);
      }
      const Vector3<S> bias = plausibleBias(helperBias());
      const S bias_sigma = st.ekf_running
                               ? std::sqrt(st.ekf.meanBiasVariance())
                               : params_.ekf.initial_bias_sigma;
      resetFilter(theta, bias, accelNoiseSigma() / std::max(radius(), S(1e-3)) / std::sqrt(n), bias_sigma);
      st.ekf_running = params_.mode != EstimatorMode::cao;
    } else {
      if (st.ekf_running) {
        st.bias_hint = st.ekf.bias();
        st.has_bias_hint = true;
      }
      st.ekf_running = false;
    }
    return true;
  }
  // Drops the proposal: the axis and zero in use stay as they are. Returns false when nothing is proposed.
  bool discardProposal() {
    if (!state_.proposal_pending) return false;
    state_.proposal_pending = false;
    return true;
  }
  // Ends the calibration with every position captured so far (offline use: feed a whole file, then finish).
  // A stationary segment still open counts if long enough.
  const CalibrationResult<S>& finishCalibration() {
    if (!state_.calibrating) return state_.result;
    if (state_.was_stationary) closeSegment();
    if (state_.calibrating) decideCalibration();
    return state_.result;
  }
  CalibrationProgress<S> calibrationProgress() const {
    CalibrationProgress<S> p;
    p.positions_captured = static_cast<uint8_t>(state_.calibration_positions.count);
    p.positions_needed = params_.calibration.positions_needed;
    p.stationary = state_.was_stationary;
    p.active = state_.calibrating;
    return p;
  }
  const CalibrationResult<S>& calibrationResult() const { return state_.result; }
  const AxisEstimate<S>& axis() const { return state_.axis; }
  bool axisValid() const { return state_.axis_valid; }

  // A recording that never rests (or whose stops came too late): θ := 0 at the next sample, where the filter
  // starts from the gyroscope with the bias prior instead of waiting for a stop; ā₀ is that sample's reading
  // (so a later stop's accelerometer update is gated against a reference that may hold motion terms). Needs an
  // axis; ends at the next sample or at setAxis().
  void startAtNextSample() { state_.start_at_next = true; }

  // rad², what the measurement model's own uncertainty adds to θ at this angle: the calibration's (axis
  // direction, gravity-circle centre) and the accelerometer bias walk since the zero. Errors common to every
  // sample at a position, so they are no measurement noise for the filter, but they are in sigma_deg (improved
  // mode).
  S modelAngleVariance(S theta) const {
    if (!improved() || !state_.axis_valid) return S(0);
    return calibrationAngleVariance(theta) + accelWalkVariance();
  }
  // rad², the calibration's part: zero at the zero position, largest opposite it: (2 sin(θ/2))² (σ_v² + σ_c²/r²).
  S calibrationAngleVariance(S theta) const {
    const S chord = S(2) * std::sin(S(0.5) * theta);
    const S r = std::max(radius(), S(1e-3));
    return chord * chord *
           (state_.axis.axis_sigma * state_.axis.axis_sigma + state_.axis.centre_sigma * state_.axis.centre_sigma / (r * r));
  }

  // rad², the accelerometer bias walk since ā₀ was read: each channel's bias has moved by walk² (t - t₀) in
  // variance, and the reading's component along the circle's tangent turns θ by it over the radius r. Common to
  // every sample of a stop (no measurement noise for the filter, as the calibration's): walk² (t - t₀) / r².
  S accelWalkVariance() const {
    if (!improved() || !state_.zero_set) return S(0);
    const S walk = params_.sensor.accel_bias_walk;
    const S r = std::max(radius(), S(1e-3));
    return walk * walk * std::max(state_.last_t - state_.zero_time, S(0)) / (r * r);
  }

  // Tare: theta := 0 at the current stationary position, or the next one if moving.
  void setZero() { state_.zero_pending = true; }
  bool zeroPending() const { return state_.zero_pending; }
  uint32_t steps() const { return state_.steps; }  // step_detected samples so far
  S lastStep() const { return state_.last_step; }  // rad, size of the last one
  // The zero to keep: valid once final (not while it is still being averaged at its stop, nor with a
  // setZero() pending).
  ZeroReference<S> zeroReference() const {
    ZeroReference<S> zero;
    zero.accel = state_.zero_accel;
    zero.valid = state_.zero_set && !state_.zero_capturing && !state_.zero_pending;
    return zero;
  }
  // After setAxis(): θ is measured from this stored ā₀ again. At the first stop the filter starts from the
  // angle the accelerometer gives against it, instead of taking a new zero there. Returns false (and changes
  // nothing) for an invalid or non-finite zero, without an axis, or while calibrating.
  bool restoreZero(const ZeroReference<S>& zero) {
    if (!zero.valid || !zero.accel.allFinite() || zero.accel.squaredNorm() <= S(0) || !state_.axis_valid ||
        state_.calibrating)
      return false;
    state_.zero_accel = zero.accel;
    state_.zero_time = state_.last_t;  // the stored zero's age is unknown: the walk counts from the restore
    state_.zero_set = true;
    state_.zero_capturing = false;
    state_.zero_pending = false;
    state_.ekf_running = false;
    state_.cao_previous = S(0);
    state_.cao_turns = 0;
    return true;
  }

  // Moves the time origin `offset` s later: every stored time moves with it, so a caller can keep sample.t
  // small (float resolution) on a device that runs for weeks. Samples after the call use the new origin.
  void rebaseTime(S offset) {
    state_.last_t -= offset;
    state_.zero_time -= offset;
    state_.segment_start -= offset;
    state_.paper_zvd.rebaseTime(offset);
    state_.robust_zvd.rebaseTime(offset);
    state_.rollback.rebaseTime(offset);
    state_.segment_history.rebaseTime(offset);
    state_.lever_window.rebaseTime(offset);
    state_.motion_after_first -= offset;
    state_.motion_after_last -= offset;
  }

  AngleOutput<S> update(const ImuSample<S>& sample) {
    AngleEngineState<S>& st = state_;
    if (!sample.accel.allFinite() || !sample.gyro.allFinite() || !std::isfinite(sample.t) ||
        (st.has_last && !(sample.t > st.last_t))) {
      AngleOutput<S> rejected = st.output;
      rejected.status |= input_rejected;
      return rejected;
    }
    uint16_t status = 0;
    st.trace.filtered = false;
    st.trace.rate_noise_row = AngleEkf<S>::Vector::Unit(AngleEkf<S>::rate_noise_index);
    st.trace.rolled_back = false;
    const S nominal_step = S(1) / params_.sensor.sample_rate;
    const S dt = st.has_last ? sample.t - st.last_t : nominal_step;
    const Vector3<S> previous_gyro = st.has_last ? st.last_gyro : sample.gyro;
    const Vector3<S> previous_accel = st.has_last ? st.last_accel : sample.accel;
    st.last_accel = sample.accel;
    st.has_last = true;
    st.last_t = sample.t;
    st.last_gyro = sample.gyro;
    const S step = std::min(dt, params_.ekf.max_time_step);
    if (dt > params_.ekf.max_time_step) {
      // Nothing is known about the gap: the stop (if any) ends and stationarity must be seen afresh.
      status |= gap;
      if (st.was_stationary) closeSegment();
      st.paper_zvd.reset();
      st.robust_zvd.restart();
      st.lever_window.clear();
      // Improved mode: after a gap that leaves the angle unknown (σ would pass gap_restart_sigma) the filter
      // starts again at the next stop from the accelerometer and the zero, keeping its bias; inflating σ that far
      // would break the float covariance (and with it the innovation gate).
      if (improved() && st.ekf_running &&
          (dt - params_.ekf.max_time_step) * params_.ekf.gap_rate_sigma > params_.ekf.gap_restart_sigma) {
        st.bias_hint = st.ekf.bias();
        st.has_bias_hint = true;
        st.ekf_running = false;
        st.rollback.clear();
      }
    }
    const bool saturated_now = (sample.accel.cwiseAbs().maxCoeff() >= params_.sensor.accel_range) ||
                               (sample.gyro.cwiseAbs().maxCoeff() >= params_.sensor.gyro_range);
    if (saturated_now) status |= saturated;

    const bool stationary =
        (params_.mode == EstimatorMode::paper ? st.paper_zvd.update(sample) : st.robust_zvd.update(sample)) &&
        !saturated_now;
    const Vector3<S> bias = helperBias();
    if (!stationary && st.was_stationary) {
      // The stop has ended: undo its last updates (onset_rollback.hpp) before the stop is used (closeSegment).
      if (improved() && st.ekf_running && params_.improved.onset_lag > S(0))
        rollBackStop(sample.t, params_.improved.onset_lag, status);
      closeSegment();  // before this sample: the stop ended one sample ago
    }
    if (stationary && st.was_stationary && !(status & gap) && improved())
      measureNoise(sample.accel - previous_accel, sample.gyro - previous_gyro);
    if (stationary && !st.was_stationary) openSegment(sample);
    st.was_stationary = stationary;
    st.stationary_run = stationary ? st.stationary_run + 1 : 0;

    const Vector3<S> rate = (sample.gyro - bias);
    st.rate_integral += rate * step;
    if (stationary) {
      st.segment.accel += sample.accel - st.segment_reference;
      st.segment.gyro += sample.gyro;
      st.segment.integral += st.rate_integral;
      st.segment.samples += S(1);
      if (improved()) {
        st.segment_history.add(st.segment, sample.t, params_.improved.snapshot_interval);
        if (!st.segment_head_set &&
            st.segment.samples >= std::round(params_.improved.zero_rate_settle * params_.sensor.sample_rate)) {
          st.segment_head = st.segment;
          st.segment_head_set = true;
        }
      }
    } else {
      if (st.calibrating && st.has_bias_hint) st.calibration_gyro.add(rate, step, params_.calibration.gyro_min_rate);
      if (st.axis_valid) st.motion_gyro.add(rate, step, params_.calibration.gyro_min_rate);
    }
    if (stationary && st.zero_pending && st.axis_valid) beginZero();
    if (st.zero_capturing) {
      st.zero_accel = segmentMean();
      st.reference_changed = true;  // the zero is still being averaged: θ follows it by design
    }

    AngleOutput<S> out;
    out.stationary = stationary;
    if (st.axis_valid) {
      if (st.start_at_next) startHere(sample);
      if (!st.ekf_running && stationary && params_.mode != EstimatorMode::cao) {
        if (st.zero_set)
          resumeFromZero();  // only after restoreZero(): every other path starts the filter with its zero
        else
          beginZero();
      }
      if (!st.zero_set && stationary && params_.mode == EstimatorMode::cao) beginZero();
      if (params_.mode == EstimatorMode::cao) {
        runBaseline(sample, out);
      } else if (st.ekf_running) {
        runFilter(sample, previous_gyro, dt, step, stationary, saturated_now, status, out);
        if (stationary) {
          st.segment.theta += st.ekf.thetaUnwrapped();
          st.segment.theta_samples += S(1);
        }
      }
    }
    if (st.axis_valid && (params_.mode == EstimatorMode::cao ? !st.zero_set : !st.ekf_running)) status |= awaiting_stop;
    // No angle (no axis, or waiting for a stop): theta 0 with sigma 0 would read as a confident zero.
    if (!st.axis_valid || (status & awaiting_stop)) out.sigma = pi<S>;
    status |= statusBits();
    if (watchForStep(out, status)) status |= step_detected;
    st.reference_changed = false;
    out.status = status;
    st.output = out;
    return out;
  }

 private:
  // ---- state helpers ----
  void resetState() {
    // Rebuilt in place: the state is ~12 KiB in float, a temporary of it would overflow the device's 8 KiB stack.
    state_.~AngleEngineState<S>();
    new (&state_) AngleEngineState<S>();
    state_.paper_zvd = PaperZeroVelocityDetector<S>(params_.paper_zvd, params_.sensor.sample_rate);
    state_.robust_zvd = RobustZeroVelocityDetector<S>(
        params_.robust_zvd, params_.sensor.sample_rate,
        improved() ? params_.sensor.gyro_bias_limit : std::numeric_limits<S>::infinity());
  }
  // Per-sample noise of a white density over the Nyquist band: sigma = density * sqrt(rate / 2).
  S accelSampleSigma() const {
    return params_.sensor.accel_noise_density * std::sqrt(S(0.5) * params_.sensor.sample_rate);
  }
  // The same as measured at stops (accel_noise_ratio; the datasheet's until a stop is seen, and in the modes that
  // do not measure): what the stop means, the calibration's fits and the filter's starts are uncertain by.
  S accelNoiseSigma() const { return accelSampleSigma() * std::sqrt(state_.accel_noise_ratio); }
  bool improved() const { return params_.mode == EstimatorMode::improved; }
  // rad/s/√Hz, the gyro's white noise as the prediction integrates it (measured at stops where it exceeds the
  // datasheet's; trapezoidal rate halves the variance); rad/s/√s, the bias random walk, the datasheet's plus
  // what the stops' bias innovations showed beyond it (stopBiasInnovation).
  S rateNoiseDensity() const {
    return params_.sensor.gyro_noise_density * std::sqrt(S(0.5) * state_.gyro_noise_ratio);
  }
  S biasWalk() const {
    return std::sqrt(params_.sensor.gyro_bias_walk * params_.sensor.gyro_bias_walk + state_.bias_walk_excess);
  }

  // Bias for the helpers that run without the filter (gyro axis, calibration handover).
  // Improved mode, where the filter starts: a bias component beyond the gyro's specified limit came from a stop
  // that was a slow turn; the prior's mean (0) is the better start.
  Vector3<S> plausibleBias(Vector3<S> bias) const {
    if (!improved()) return bias;
    for (int i = 0; i < 3; ++i)
      if (std::abs(bias(i)) > params_.sensor.gyro_bias_limit) bias(i) = S(0);
    return bias;
  }
  Vector3<S> helperBias() const {
    if (state_.ekf_running) return state_.ekf.bias();
    if (state_.has_bias_hint) return state_.bias_hint;
    return params_.mode == EstimatorMode::paper ? Vector3<S>::Zero() : state_.robust_zvd.gyroBias();
  }

  // Sample to sample while stationary, θ moves by filter noise (well under σ); a move beyond step_sigmas σ has
  // a cause the filter does not model (a sign flip, a bump, a wrong update) and must not pass unmarked.
  bool watchForStep(const AngleOutput<S>& out, uint16_t status) {
    AngleEngineState<S>& st = state_;
    const AngleOutput<S>& previous = st.output;
    // The accelerometer-only baseline has no filter: its samples are independent, 5σ apart by chance.
    if (params_.mode == EstimatorMode::cao || !out.stationary || !previous.stationary || st.reference_changed)
      return false;
    const uint16_t unsettled = awaiting_stop | gap | input_rejected | saturated;
    const uint16_t reference = axis_valid | zero_set | calibrating | proposal_pending;
    if (((status | previous.status) & unsettled) || ((status ^ previous.status) & reference) ||
        !(status & axis_valid))
      return false;
    const S step = std::abs(wrapAngle(out.theta - previous.theta));
    if (!(step > params_.step_sigmas * std::max(out.sigma, previous.sigma))) return false;
    ++st.steps;
    st.last_step = step;
    return true;
  }

  uint16_t statusBits() const {
    uint16_t s = 0;
    if (state_.axis_valid) s |= axis_valid;
    if (state_.zero_set) s |= zero_set;
    if (state_.calibrating) s |= calibrating;
    if (state_.proposal_pending) s |= proposal_pending;
    if (state_.slip) s |= slip_suspected;
    if (state_.axis_valid && state_.axis.elevation > params_.calibration.warn_elevation) s |= axis_steep;
    if (state_.axis_valid && state_.axis.from_gyro) s |= gyro_axis_used;
    if (state_.axis_valid && state_.axis.centre_estimated) s |= centre_estimated;
    return s;
  }

  void openSegment(const ImuSample<S>& sample) {
    AngleEngineState<S>& st = state_;
    st.segment_reference = sample.accel;
    st.segment = SegmentSums<S>{};
    st.segment_history.clear();
    st.segment_head_set = false;
    st.segment_start = sample.t;
    st.stop_rate_sum.setZero();
    st.stop_rate_count = 0;
    st.rate_integral.setZero();
    st.after_last_position = false;
    checkMotionAxis();
  }
  // Improved mode: the stop's last onset_lag seconds may already be the next move (onset_rollback.hpp): its
  // averages leave them out. A zero still being captured at this stop moves with them, and θ with the zero.
  // Its first zero_rate_settle seconds go too (settledSegment).
  void trimSegment() {
    AngleEngineState<S>& st = state_;
    const ImprovedParams<S>& ip = params_.improved;
    SegmentSums<S> trimmed = st.segment;
    const bool tail = improved() && ip.onset_lag > S(0) &&
                      st.segment_history.trimmed(st.last_t, ip.onset_lag, minimumSegmentSamples(), trimmed);
    const bool head = improved() && settledSegment(trimmed, trimmed);
    st.segment_head_set = false;
    if (!tail && !head) return;
    const Vector3<S> old_zero = st.zero_accel;
    st.segment = trimmed;
    if (!st.zero_capturing || !st.axis_valid) return;
    st.zero_accel = segmentMean();
    const Vector3<S> c = modelCentre();
    const S shift = angleAbout<S>(st.axis.v, st.zero_accel - c, old_zero - c);  // θ_new(x) = θ_old(x) + shift
    if (st.ekf_running) st.ekf.shiftTheta(shift);
    for (int i = 0; i < st.positions.count; ++i) st.positions.items[static_cast<std::size_t>(i)].theta += shift;
    st.segment.theta += shift * st.segment.theta_samples;
    st.rollback.clear();
    st.reference_changed = true;
  }
  // A stop's means leave out its first zero_rate_settle seconds, where the slow tail of the move that led to it
  // may still be turning (the detector's thresholds pass it): with a lever arm r its tangential acceleration
  // α r is in the accelerometer, and a few such samples bend the stop's mean, the calibration's circle and the
  // zero. Only while what remains is min_position_duration long. False: the sums stay whole.
  bool settledSegment(const SegmentSums<S>& sums, SegmentSums<S>& out) const {
    const SegmentSums<S>& h = state_.segment_head;
    if (!state_.segment_head_set || sums.samples - h.samples < minimumSegmentSamples()) return false;
    out = sums;
    out.accel -= h.accel;
    out.gyro -= h.gyro;
    out.integral -= h.integral;
    out.samples -= h.samples;
    out.theta -= h.theta;
    out.theta_samples -= h.theta_samples;
    return true;
  }
  S minimumSegmentSamples() const { return params_.calibration.min_position_duration * params_.sensor.sample_rate; }
  Vector3<S> segmentMean() const {
    SegmentSums<S> sums = state_.segment;
    if (improved()) settledSegment(state_.segment, sums);
    const S n = std::max(sums.samples, S(1));
    return state_.segment_reference + sums.accel / n;
  }

  // A stop has ended: it becomes a calibration position, or refines the axis while measuring.
  void closeSegment() {
    AngleEngineState<S>& st = state_;
    st.was_stationary = false;
    trimSegment();
    st.zero_capturing = false;
    const S n = st.segment.samples;
    if (n < S(1)) return;
    st.bias_hint = st.segment.gyro / n;
    st.has_bias_hint = true;
    stopBiasInnovation();
    const S duration = n / params_.sensor.sample_rate;
    const bool long_enough = duration >= params_.calibration.min_position_duration;
    PositionMean<S> position;
    position.accel = segmentMean();
    position.samples = n;
    if (st.calibrating) {
      if (!long_enough) {
        ++st.short_segments;
        return;
      }
      st.calibration_positions.add(position);
      const uint8_t needed = params_.calibration.positions_needed;
      if ((needed > 0 && st.calibration_positions.count >= needed) || st.calibration_positions.full())
        decideCalibration();
      return;
    }
    if (!st.axis_valid || !long_enough) return;
    checkStopHeight(position.accel);
    if (improved() && params_.calibration.online_refinement && st.ekf_running && st.segment.theta_samples > S(0)) {
      position.theta = st.segment.theta / st.segment.theta_samples;
      refine(position);
    }
  }

  // Covariance matching of the bias walk: the mean of a stop's zero-rate samples against the bias the filter
  // brought into the stop has variance P_b + σ_g²/n, P_b holding the walk variance the filter added since the
  // last stop (its walk × the time). The square's excess over that, plus what the filter added, is the walk
  // variance this interval showed: summed over stops and divided by their time (a ratio of sums, so that a short
  // interval counts little), it estimates the walk; the datasheet's stands for walk_prior_time of evidence, so a
  // few stops cannot move it far. Beyond the datasheet's (at most 100x its variance) it is added to the walk.
  static constexpr S walk_prior_time = S(30);  // s
  void stopBiasInnovation() {
    AngleEngineState<S>& st = state_;
    const int minimum = static_cast<int>(std::lround(params_.calibration.min_position_duration * params_.sensor.sample_rate / S(4)));
    if (!improved() || !st.ekf_running || st.stop_rate_count < std::max(minimum, 1)) return;
    const bool previous = st.has_bias_stop;
    const S elapsed = st.stop_rate_start - st.last_bias_stop;
    st.has_bias_stop = true;
    st.last_bias_stop = st.last_t;
    if (!previous || !(elapsed > S(0))) return;
    const SensorParams<S>& sensor = params_.sensor;
    const S count = S(st.stop_rate_count);
    const Vector3<S> innovation = st.stop_rate_sum / count - st.stop_bias_prior;
    const S sample_variance = st.gyro_noise_ratio * sensor.gyro_noise_density * sensor.gyro_noise_density *
                              S(0.5) * sensor.sample_rate;
    const S expected = st.stop_bias_variance + sample_variance / count;
    const S datasheet = sensor.gyro_bias_walk * sensor.gyro_bias_walk;
    const S used = biasWalk() * biasWalk();
    if (!(st.walk_time > S(0))) {
      st.walk_time = walk_prior_time;
      st.walk_evidence = datasheet * walk_prior_time;
    }
    // The filter's walk variance grew from the last kept update of the previous stop (the onset rollback undid
    // its last onset_lag) to this stop's first zero-rate sample.
    const S grown = elapsed + params_.improved.onset_lag;
    st.walk_evidence += innovation.squaredNorm() / S(3) - expected + used * grown;
    st.walk_time += grown;
    // Used once the stops hold as much evidence as the prior: a handful of stops (a calibration, then no rest)
    // tells noise, not walk.
    if (st.walk_time >= S(2) * walk_prior_time)
      st.bias_walk_excess = std::clamp(st.walk_evidence / st.walk_time - datasheet, S(0), S(99) * datasheet);
  }

  void decideCalibration() {
    AngleEngineState<S>& st = state_;
    st.calibrating = false;
    CalibrationParams<S> p = params_.calibration;
    if (!improved()) {
      p.fit_centre = false;
      p.gyro_fallback = false;
    }
    st.after_last_position = true;
    const bool exact_three = params_.mode == EstimatorMode::paper && st.calibration_positions.count == 3;
    st.result = evaluateCalibration(st.calibration_positions, st.calibration_gyro, p, accelNoiseSigma(),
                                    st.short_segments, exact_three);
    if (!st.result.accepted) return;
    // A recalibration of the same hinge keeps its positive direction; the first-move rule is for new ones.
    const S along = st.result.axis.v.dot(st.previous_axis);
    if (!exact_three && std::abs(along) >= S(0.5) && along < S(0)) st.result.axis.v = -st.result.axis.v;
    if (params_.calibration.hold_for_acceptance) {
      st.proposal_pending = true;
      return;
    }
    st.positions = st.calibration_positions;
    acceptAxis(st.result.axis);
    // Zero at the first calibration position; the angle now is that of the last position plus the gyro since.
    st.zero_accel = st.positions.items[0].accel;
    st.zero_time = st.last_t;  // a few seconds late (the first calibration stop's time is not kept)
    st.zero_set = true;
    st.zero_capturing = false;
    const PositionMean<S>& last = st.positions.items[static_cast<std::size_t>(st.positions.count - 1)];
    const Vector3<S> c = modelCentre();
    S theta = angleAbout<S>(st.axis.v, st.zero_accel - c, last.accel - c);
    const S n = std::max(st.segment.samples, S(1));
    if (!st.was_stationary) theta += st.axis.v.dot(st.rate_integral - st.segment.integral / n);
    for (int i = 0; i < st.positions.count; ++i) {
      PositionMean<S>& q = st.positions.items[static_cast<std::size_t>(i)];
      q.theta = angleAbout<S>(st.axis.v, st.zero_accel - c, q.accel - c);
    }
    if (params_.mode == EstimatorMode::cao) return;
    resetFilter(theta, plausibleBias(st.bias_hint), accelNoiseSigma() / std::max(radius(), S(1e-3)) / std::sqrt(n),
                params_.ekf.initial_bias_sigma);
    st.ekf_running = true;
    if (!improved()) st.positions.clear();
  }

  // The filter starts afresh (θ, b; the lever arm is kept): nothing of before is rolled back or used.
  void resetFilter(S theta, const Vector3<S>& bias, S theta_sigma, S bias_sigma) {
    state_.ekf.reset(theta, bias, theta_sigma, bias_sigma);
    state_.rollback.clear();
    state_.lever_window.clear();
    state_.rate_noise_pending = false;
    ++state_.trace.chain;
  }
  bool leverModel() const { return improved() && params_.improved.moving_accel_update; }

  // The sign is kept as given, except in paper mode (§2.1 as written).
  void acceptAxis(const AxisEstimate<S>& axis) {
    state_.ekf.resetLever(leverModel() ? params_.improved.lever_sigma : S(0));
    state_.motion_noise = S(0);
    state_.motion_power = S(0);
    state_.motion_lag = S(0);
    state_.motion_lag2 = S(0);
    state_.motion_consecutive = 0;
    state_.axis = axis;
    state_.axis.v = axis.v.normalized();
    if (params_.mode == EstimatorMode::paper) state_.axis.v = canonicalAxis<S>(state_.axis.v);
    state_.axis_valid = true;
    state_.motion_gyro.reset();
  }

  // Starts the zero capture at the current stop: theta := 0 here.
  void beginZero() {
    AngleEngineState<S>& st = state_;
    st.reference_changed = true;
    st.zero_pending = false;
    st.zero_set = true;
    st.zero_capturing = true;
    st.zero_accel = segmentMean();
    st.zero_time = st.last_t;
    st.cao_previous = S(0);
    st.cao_turns = 0;
    const bool running = st.ekf_running;
    const S previous_theta = running ? st.ekf.thetaUnwrapped() : S(0);
    const Vector3<S> bias =
        running ? st.ekf.bias() : plausibleBias(st.has_bias_hint ? st.bias_hint : helperBias());
    const S bias_sigma = running ? std::sqrt(st.ekf.meanBiasVariance())
                                 : params_.ekf.initial_bias_sigma;
    resetFilter(S(0), bias, S(1e-6), bias_sigma);
    st.ekf_running = true;
    // Stored stops keep their place relative to the new zero (online refinement merges by angle).
    for (int i = 0; i < st.positions.count; ++i) st.positions.items[static_cast<std::size_t>(i)].theta -= previous_theta;
  }

  // startAtNextSample(): the zero is this sample, the filter starts here (the baseline just takes the zero).
  void startHere(const ImuSample<S>& sample) {
    AngleEngineState<S>& st = state_;
    st.start_at_next = false;
    st.reference_changed = true;
    st.zero_accel = sample.accel;
    st.zero_time = sample.t;
    st.zero_set = true;
    st.zero_capturing = false;
    st.zero_pending = false;
    st.cao_previous = S(0);
    st.cao_turns = 0;
    if (params_.mode == EstimatorMode::cao) return;
    resetFilter(S(0), plausibleBias(helperBias()), S(1e-6), params_.ekf.initial_bias_sigma);
    st.ekf_running = true;
    st.started_here = true;  // θ = 0 at this very sample: runFilter does not integrate into it
  }

  // Starts the filter at a stop against a restored zero: θ from the accelerometer, uncertain by one sample.
  void resumeFromZero() {
    AngleEngineState<S>& st = state_;
    st.reference_changed = true;
    const Vector3<S> c = modelCentre();
    const S theta = angleAbout<S>(st.axis.v, st.zero_accel - c, segmentMean() - c);
    const Vector3<S> bias = plausibleBias(st.has_bias_hint ? st.bias_hint : helperBias());
    resetFilter(theta, bias, accelNoiseSigma() / std::max(radius(), S(1e-3)), params_.ekf.initial_bias_sigma);
    st.ekf_running = true;
  }

  Vector3<S> modelCentre() const {
    if (state_.axis.centre_estimated) return state_.axis.centre;
    return state_.axis.v.dot(state_.zero_accel) * state_.axis.v;  // paper model: R(θ)ᵀ ā₀
  }
  S radius() const { return perpendicularPart<S>(state_.zero_accel - modelCentre(), state_.axis.v).norm(); }

  // ---- measurement ----
  void runBaseline(const ImuSample<S>& sample, AngleOutput<S>& out) {
    AngleEngineState<S>& st = state_;
    if (!st.zero_set) return;
    const S theta = caoAngle<S>(st.axis.v, st.zero_accel, sample.accel);
    const S jump = theta - st.cao_previous;
    if (jump > pi<S>) --st.cao_turns;
    if (jump < -pi<S>) ++st.cao_turns;
    st.cao_previous = theta;
    out.theta = theta;
    out.theta_unwrapped = theta + S(2) * pi<S> * S(st.cao_turns);
    out.sigma = accelSampleSigma() / std::max(radius(), S(1e-3));
  }

  void runFilter(const ImuSample<S>& sample, const Vector3<S>& previous_gyro, S dt, S step, bool stationary,
                 bool saturated_now, uint16_t& status, AngleOutput<S>& out) {
    AngleEngineState<S>& st = state_;
    const SensorParams<S>& sensor = params_.sensor;
    const ImprovedParams<S>& ip = params_.improved;
    const Vector3<S>& v = st.axis.v;
    const Vector3<S> rate =
        improved() && ip.trapezoidal_rate ? Vector3<S>(S(0.5) * (sample.gyro + previous_gyro)) : sample.gyro;
    // A slow onset inside the detector's stop: undo the stop's last updates now, not when the detector sees it.
    const bool onset = improved() && stationary && onsetSuspected();
    if (onset && !st.onset_suspected && ip.onset_lag > S(0)) rollBackStop(sample.t, ip.onset_rate_lag, status);
    st.onset_suspected = onset;
    const bool predicted = !st.started_here;
    if (st.rate_noise_pending) {
      // The last moving update's transition of u (lever_model.hpp), part of this sample's prediction.
      st.rate_noise_pending = false;
      st.ekf.transformRateNoise(st.rate_noise_next.row,
                                st.rate_noise_next.input +
                                    st.rate_noise_next.row.dot(st.ekf.state() - st.rate_noise_next.from),
                                st.rate_noise_next.variance);
      st.trace.rate_noise_row = st.rate_noise_next.row;
    }
    if (predicted) st.ekf.predict(rate, v, step, rateNoiseDensity(), biasWalk());
    if (predicted && leverModel()) st.ekf.walkLever(ip.lever_walk, step);
    st.started_here = false;
    if (!stationary) st.rollback.clear();
    if (improved() && stationary && ip.onset_lag > S(0)) {
      if (st.rollback.active()) st.rollback.add(st.ekf, rate, step, sample.t, ip.snapshot_interval);
      else st.rollback.begin(st.ekf, sample.t);
    }
    if (stationary && st.stationary_run <= 1) {
      st.refused_time = S(0);
      st.arrival_rolled_back = false;
      st.arrival_refusals = 0;
    }
    if (dt > step) {
      const S lost = (dt - step) * params_.ekf.gap_rate_sigma;
      st.ekf.inflateAngleVariance(lost * lost);
    }
    const S accel_variance =
        st.accel_noise_ratio * sensor.accel_noise_density * sensor.accel_noise_density / (S(2) * step);
    if (params_.ekf.keep_trace) {
      st.trace.filtered = true;
      st.trace.predicted = st.ekf;
      st.trace.increment = predicted ? v.dot(rate) * step : S(0);
      if (predicted) st.trace.clock += step;
    }
    if (leverModel()) {
      typename LeverWindow<S>::Row row;
      row.t = sample.t;
      row.gyro = sample.gyro;
      row.accel = sample.accel;
      row.increment = predicted ? v.dot(rate) * step : S(0);
      row.step = predicted ? step : S(0);
      row.usable = !stationary && !saturated_now;
      st.lever_window.push(row);
      movingUpdate(status, out);
    }
    // Delayed zero-rate samples.
    const int delay = std::clamp(static_cast<int>(std::lround(params_.improved.zero_rate_delay * sensor.sample_rate)), 0,
                                 AngleEngineState<S>::delay_capacity - 1);
    const Vector3<S> delayed = st.gyro_delay[static_cast<std::size_t>((st.delay_head + AngleEngineState<S>::delay_capacity - delay) %
                                                                       AngleEngineState<S>::delay_capacity)];
    st.delay_head = (st.delay_head + 1) % AngleEngineState<S>::delay_capacity;
    st.gyro_delay[static_cast<std::size_t>(st.delay_head)] = sample.gyro;

    if (params_.mode == EstimatorMode::paper) {
      // Eqs. 29-33 with the switching of §3.3.3: V_z while stationary, V while moving (P carries over).
      const S sigma2 = stationary ? accel_variance : params_.ekf.motion_accel_sigma * params_.ekf.motion_accel_sigma;
      const Vector3<S> h = rotateBack<S>(st.ekf.theta(), v, st.zero_accel);
      const Vector3<S> dh = h.cross(v);
      const S dh2 = dh.squaredNorm();
      if (dh2 > S(1e-12) && !saturated_now)
        st.ekf.updateAngle(dh.dot(sample.accel - h) / dh2, sigma2 / dh2);
    } else if (stationary) {
      const int settle = static_cast<int>(std::lround(ip.zero_rate_settle * sensor.sample_rate));
      if (ip.zero_rate_update && st.stationary_run > delay + settle) {
        const S gyro_variance =
            st.gyro_noise_ratio * sensor.gyro_noise_density * sensor.gyro_noise_density / (S(2) * step);
        // Bias prior: a stop whose mean rate is beyond the sensor's bias limit is a slow turn.
        const Vector3<S> stop_rate = st.segment.gyro / std::max(st.segment.samples, S(1));
        if (stop_rate.cwiseAbs().maxCoeff() > sensor.gyro_bias_limit) {
          status |= zero_rate_refused;
          out.refusal = UpdateRefusal::bias_prior;
        } else {
          if (st.stop_rate_count == 0) {
            st.stop_rate_start = st.last_t;
            st.stop_bias_prior = st.ekf.bias();
            st.stop_bias_variance = st.ekf.meanBiasVariance();
          }
          st.stop_rate_sum += delayed;
          ++st.stop_rate_count;
          for (int i = 0; i < 3; ++i) {
            const S innovation = delayed(i) - st.ekf.bias()(i);
            const S s = st.ekf.covariance()(1 + i, 1 + i) + gyro_variance;
            if (innovation * innovation > ip.innovation_gate * ip.innovation_gate * s) {
              status |= zero_rate_refused;
              out.refusal = UpdateRefusal::rate_innovation;
              continue;
            }
            st.ekf.updateBias(i, innovation, gyro_variance);
          }
        }
      }
      const Vector3<S> c = modelCentre();
      const Vector3<S> reading = sample.accel - c;
      const Vector3<S> reference = st.zero_accel - c;
      const Vector3<S> in_plane = perpendicularPart<S>(reading, v);
      const S r = in_plane.norm();
      const S radial = r - perpendicularPart<S>(reference, v).norm();
      const S axial = v.dot(reading - reference);
      const S gate = std::max(ip.model_gate, S(6) * std::sqrt(accel_variance));
      if (st.onset_suspected) {
        // A zero-rate refusal of this sample (bias_prior: a slow turn) says the same more precisely: it stays.
        status |= accel_refused;
        if (out.refusal == UpdateRefusal::none) out.refusal = UpdateRefusal::onset_rate;
      } else if (r > S(1e-3) && radial * radial + axial * axial < gate * gate) {
        const S measured = angleAbout<S>(v, reference, reading);
        const S variance = accel_variance / (r * r);
        const S gate2 = ip.innovation_gate * ip.innovation_gate;
        const auto passes = [&] {
          const S innovation = wrapAngle(measured - st.ekf.theta());
          return innovation * innovation <= gate2 * (st.ekf.covariance()(0, 0) + variance);
        };
        bool accepted = passes();
        // Refused arrival_refusals times in a row in the stop's first zero_rate_settle (which its means leave out
        // too): the detector took the arriving move's slow tail for the stop, and its α r (large on a long lever)
        // went into θ while σ shrank, so the stop's good readings fail the gate. Undo the stop's updates so far,
        // once (the rate integral kept), and judge this reading again.
        if (accepted) {
          st.arrival_refusals = 0;
        } else if (ip.arrival_refusals > 0 && st.stationary_run <= settle && !st.arrival_rolled_back &&
                   ip.onset_lag > S(0) && ++st.arrival_refusals >= ip.arrival_refusals) {
          st.arrival_rolled_back = true;
          rollBackStop(sample.t, ip.zero_rate_settle, status);
          if (params_.ekf.keep_trace) st.trace.predicted = st.ekf;  // this sample's prediction is the rollback's
          accepted = passes();
        }
        const S innovation = wrapAngle(measured - st.ekf.theta());
        if (accepted) {
          st.refused_time = S(0);
          st.ekf.updateAngle(innovation, variance);
        } else if ((st.refused_time += step) >= ip.reanchor_after) {
          // Refused for this long at a stop: the angle is off by more than its sigma said. Widen the angle's
          // variance to cover the disagreement and take the accelerometer (watchForStep marks the step).
          st.refused_time = S(0);
          st.ekf.inflateAngleVariance(innovation * innovation);
          st.ekf.updateAngle(innovation, variance);
        } else {
          status |= accel_refused;
          out.refusal = UpdateRefusal::accel_innovation;
        }
      } else {
        status |= accel_refused;
        out.refusal = UpdateRefusal::off_gravity_model;
      }
    }
    out.theta = st.ekf.theta();
    out.theta_unwrapped = st.ekf.thetaUnwrapped();
    out.sigma = std::sqrt(st.ekf.thetaSigma() * st.ekf.thetaSigma() + modelAngleVariance(out.theta));
    out.bias_along_axis = v.dot(st.ekf.bias());
  }

  // Undoes the stop's updates of its last `lag` seconds (onset_rollback.hpp), the rate integral kept.
  void rollBackStop(S t, S lag, uint16_t& status) {
    AngleEngineState<S>& st = state_;
    S rolled{};
    if (st.rollback.rollBack(st.ekf, st.axis.v, t, lag, rateNoiseDensity(), biasWalk(), rolled,
                             st.trace.rolled_back_from)) {
      status |= onset_rolled_back;
      st.trace.rolled_back = true;
      // The snapshot's u stands: a moving update's transition of it, pending or taken, is dropped with the rest.
      st.rate_noise_pending = false;
      st.trace.rate_noise_row = AngleEkf<S>::Vector::Unit(AngleEkf<S>::rate_noise_index);
    }
  }

  // The detector's window mean of the rate along v, less the filter's bias, against its noise (the measured
  // per-sample gyro noise over the window's samples, plus the bias's variance along v): beyond onset_rate_sigmas
  // the surface turns, however slowly. The detector's own threshold (RobustZvdParams::rate_threshold, on the norm,
  // with its own bias) is many times that noise, so a minimum-jerk onset passes it only ~0.3 s in, while α r
  // already bends the accelerometer's angle by several sigma.
  bool onsetSuspected() const {
    const AngleEngineState<S>& st = state_;
    const S k = params_.improved.onset_rate_sigmas;
    if (!(k > S(0)) || !st.robust_zvd.windowFull()) return false;
    const Vector3<S>& v = st.axis.v;
    const SensorParams<S>& sensor = params_.sensor;
    const S rate = v.dot(st.robust_zvd.windowRate() - st.ekf.bias());
    const S sample_variance =
        st.gyro_noise_ratio * sensor.gyro_noise_density * sensor.gyro_noise_density * S(0.5) * sensor.sample_rate;
    const S variance = sample_variance / S(st.robust_zvd.windowLength()) +
                       v.dot(st.ekf.covariance().template block<3, 3>(1, 1) * v);
    return rate * rate > k * k * variance;
  }

  // Consecutive differences at a stop hold twice the per-sample noise variance (the signal is constant): their
  // running mean, as a ratio to the datasheet figure, clipped per sample so that a bump counts little.
  void measureNoise(const Vector3<S>& accel_difference, const Vector3<S>& gyro_difference) {
    AngleEngineState<S>& st = state_;
    const SensorParams<S>& sensor = params_.sensor;
    const S weight = std::min(S(1) / (params_.improved.noise_time * sensor.sample_rate), S(1));
    const S accel_nominal = S(3) * accelSampleSigma() * accelSampleSigma();
    const S gyro_nominal = S(1.5) * sensor.gyro_noise_density * sensor.gyro_noise_density * sensor.sample_rate;
    const S a = std::min(S(0.5) * accel_difference.squaredNorm() / accel_nominal, S(9) * st.accel_noise_ratio);
    const S g = std::min(S(0.5) * gyro_difference.squaredNorm() / gyro_nominal, S(9) * st.gyro_noise_ratio);
    st.accel_noise_ratio = std::max(S(1), st.accel_noise_ratio + weight * (a - st.accel_noise_ratio));
    st.gyro_noise_ratio = std::max(S(1), st.gyro_noise_ratio + weight * (g - st.gyro_noise_ratio));
  }

  // The delayed accelerometer update of the window's centre sample while moving (lever_model.hpp), gated by a
  // chi-square test; its noise is the sensor's, the rate slope's and an excess estimated from the innovations.
  void movingUpdate(uint16_t& status, AngleOutput<S>& out) {
    AngleEngineState<S>& st = state_;
    const ImprovedParams<S>& ip = params_.improved;
    const int half = std::clamp(static_cast<int>(std::lround(ip.rate_slope_window * params_.sensor.sample_rate)), 1,
                                LeverWindow<S>::max_half);
    st.motion_wait += st.lever_window.back(0).step;
    if (st.lever_window.count() < 2 * half + 1 || !st.lever_window.back(half).usable) {
      st.motion_consecutive = 0;  // the next update's innovations have no predecessor to be compared with
      return;
    }
    if (st.motion_wait < ip.motion_interval) return;
    st.motion_wait = S(0);
    for (int i = 0; i < 2 * half + 1; ++i) {
      if (st.lever_window.back(i).gyro.cwiseAbs().maxCoeff() >= params_.sensor.gyro_range) {
        status |= accel_refused;
        out.refusal = UpdateRefusal::saturated_window;
        return;
      }
    }
    const SensorParams<S>& sensor = params_.sensor;
    const S accel_sigma = accelNoiseSigma();
    const S rate_sigma = sensor.gyro_noise_density * std::sqrt(S(0.5) * sensor.sample_rate * st.gyro_noise_ratio);
    // u := β u + e: this update's "before" window, β of it the last applied update's "after" (lever_model.hpp).
    constexpr int u = AngleEkf<S>::rate_noise_index;
    const S mean_variance = rate_sigma * rate_sigma / S(half);
    const S carry = rateNoiseCarry<S>(st.lever_window, half, st.motion_after_first, st.motion_after_last);
    st.ekf.transformRateNoise(carry * AngleEkf<S>::Vector::Unit(u), carry * st.ekf.rateNoise(),
                              (S(1) - carry * carry) * mean_variance);
    if (params_.ekf.keep_trace) {
      st.trace.predicted = st.ekf;
      st.trace.rate_noise_row *= carry;
    }
    st.motion_after_first = S(1);  // until this update is applied
    st.motion_after_last = S(0);
    const LeverMeasurement<S> m = leverMeasurement<S>(st.ekf, st.lever_window, half, st.axis.v, modelCentre(),
                                                      st.zero_accel, accel_sigma * accel_sigma, rate_sigma * rate_sigma);
    const S model = ip.motion_model_sigma * ip.motion_model_sigma + st.motion_noise;
    S chi2{}, excess{}, power{}, lag{}, lag2{};
    for (int k = 0; k < 2; ++k) {
      const S s = m.projected[k] + m.variance[k] + model;
      chi2 += m.innovation[k] * m.innovation[k] / s;
      // Clipped at the gate, so that one impact cannot blow the estimate up.
      const S clipped = std::clamp(m.innovation[k], -std::sqrt(ip.motion_gate * s), std::sqrt(ip.motion_gate * s));
      excess += clipped * clipped - m.projected[k] - m.variance[k] - ip.motion_model_sigma * ip.motion_model_sigma;
      power += clipped * clipped;
      lag += clipped * st.motion_previous[k];
      lag2 += clipped * st.motion_previous2[k];
      st.motion_previous2[k] = st.motion_previous[k];
      st.motion_previous[k] = clipped;
    }
    const S weight = std::min(ip.motion_interval / ip.motion_noise_time, S(1));
    st.motion_noise = std::max(S(0), st.motion_noise + weight * (S(0.5) * excess - st.motion_noise));
    st.motion_power += weight * (power - st.motion_power);
    if (st.motion_consecutive >= 1) st.motion_lag += weight * (lag - st.motion_lag);
    if (st.motion_consecutive >= 2) st.motion_lag2 += weight * (lag2 - st.motion_lag2);
    st.motion_consecutive = std::min(st.motion_consecutive + 1, 2);
    if (!(chi2 <= ip.motion_gate)) {
      status |= accel_refused;
      out.refusal = UpdateRefusal::lever_model_misfit;
      return;
    }
    // The excess is what the hinge model leaves out; where it is a vibration (flutter) it is narrow-band, and
    // consecutive updates see it with opposite signs (a 35 Hz flutter every 10 ms: lag-1 correlation cos(0.7π) ≈
    // -0.59). The filter's gain K on θ is small (it averages ~1/K updates), so what reaches θ is the excess's power
    // near zero frequency, not its per-update variance: its long-run variance, from the innovations' lag-1 and
    // lag-2 correlations (longRunRatio). The gate above keeps the per-update variance.
    const S update_model = ip.motion_model_sigma * ip.motion_model_sigma + st.motion_noise * longRunRatio();
    const typename AngleEkf<S>::Vector before = st.ekf.state();
    const S noise0 = m.variance[0] + update_model;  // R of measurement 0, w's share included
    st.ekf.update(m.H[0], m.innovation[0], noise0);
    const S moved = m.H[1].dot(st.ekf.state() - before);  // the first update moved the second's prediction
    st.ekf.update(m.H[1], m.innovation[1] - moved, m.variance[1] + update_model);
    // u := w at the next sample, from measurement 0's residual at the sample's final state (lever_model.hpp).
    const S gain = -m.fresh_gain * mean_variance / noise0;  // D
    st.rate_noise_next.row = -gain * m.H[0];
    st.rate_noise_next.input = gain * m.innovation[0];
    st.rate_noise_next.from = before;
    st.rate_noise_next.variance = std::max(S(0), mean_variance - gain * gain * noise0);
    st.rate_noise_pending = true;
    st.motion_after_first = m.after_first;
    st.motion_after_last = m.after_last;
  }

  // The long-run variance of the moving updates' innovations over their variance, from their lag-1 and lag-2
  // correlations ρ₁, ρ₂ fitted as an AR(2) (Yule-Walker: φ₁ = ρ₁(1 - ρ₂)/(1 - ρ₁²), φ₂ = (ρ₂ - ρ₁²)/(1 - ρ₁²)):
  // (1 - φ₁ρ₁ - φ₂ρ₂)/(1 - φ₁ - φ₂)². A narrow-band excess (a flutter's tone) is an AR(2) with its poles near the
  // unit circle, whose long-run variance is near 0; an AR(1), (1 + ρ₁)/(1 - ρ₁) (the case ρ₂ = ρ₁²), cannot
  // express it and charged a 35 Hz tone ~0.3 of its variance. At most 1: a slow error (the state's, already in P)
  // leaves the white figure. Correlations beyond the AR(2)'s stationary region (a tone with little else) give 0.
  S longRunRatio() const {
    const AngleEngineState<S>& st = state_;
    const ImprovedParams<S>& ip = params_.improved;
    if (!(st.motion_power > S(0))) return S(1);
    const S limit = ip.motion_max_anticorrelation;
    const S r1 = std::clamp(st.motion_lag / st.motion_power, -limit, limit);
    const S r2 = std::clamp(st.motion_lag2 / st.motion_power, -limit, limit);
    const S d = S(1) - r1 * r1;
    const S phi1 = r1 * (S(1) - r2) / d, phi2 = (r2 - r1 * r1) / d;
    const S innovation = std::max(S(0), S(1) - phi1 * r1 - phi2 * r2);
    const S root = S(1) - phi1 - phi2;
    return innovation < root * root ? innovation / (root * root) : S(1);
  }

  // ---- online refinement and slip ----
  void refine(PositionMean<S> position) {
    AngleEngineState<S>& st = state_;
    Positions<S>& set = st.positions;
    int nearest = -1;
    S nearest_distance = std::numeric_limits<S>::infinity();
    for (int i = 0; i < set.count; ++i) {
      const S d = std::abs(wrapAngle(set.items[static_cast<std::size_t>(i)].theta - position.theta));
      if (d < nearest_distance) {
        nearest_distance = d;
        nearest = i;
      }
    }
    if (nearest >= 0 && nearest_distance < params_.calibration.merge_separation)
      set.merge(nearest, position);
    else if (!set.full())
      set.add(position);
    else
      return;  // merging distinct stops would pull the circle inwards; max_positions is plenty for the fit
    if (set.count < 3) return;
    const CalibrationParams<S>& p = params_.calibration;
    const S sigma = accelNoiseSigma();
    const PlaneFit<S> plane = fitPlane(set, sigma);
    if (!plane.valid) return;
    AxisEstimate<S> next = st.axis;
    if (plane.axis_sigma < st.axis.axis_sigma && !st.axis.from_gyro) {
      // A refit never flips the axis in use: it keeps its sign (fitPlane's §2.1 sign means nothing here).
      next.v = plane.normal.dot(st.axis.v) < S(0) ? Vector3<S>(-plane.normal) : plane.normal;
      next.axis_sigma = plane.axis_sigma;
      next.plane_residual = plane.residual_rms;
      next.positions_used = static_cast<uint8_t>(set.count);
    }
    if (p.fit_centre) {
      const CircleFit<S> circle = fitCircleCentre(set, next.v, sigma, p.centre_prior_sigma);
      const S current = st.axis.centre_estimated ? st.axis.centre_sigma : std::numeric_limits<S>::infinity();
      if (circle.valid && (circle.centre_sigma < current || next.v != st.axis.v)) {
        next.centre = circle.centre;
        next.centre_sigma = circle.centre_sigma;
        next.centre_estimated = true;
      }
    }
    if (next.v == st.axis.v && next.centre == st.axis.centre) return;
    // Re-reference: the current stop keeps the angle the new model gives it.
    const Vector3<S> old_c = modelCentre();
    const S old_theta = angleAbout<S>(st.axis.v, st.zero_accel - old_c, position.accel - old_c);
    st.axis.v = next.v;
    st.axis.centre = next.centre;
    st.axis.centre_sigma = next.centre_sigma;
    st.axis.centre_estimated = next.centre_estimated;
    st.axis.axis_sigma = next.axis_sigma;
    st.axis.plane_residual = next.plane_residual;
    st.axis.positions_used = next.positions_used;
    const Vector3<S> new_c = modelCentre();
    const S new_theta = angleAbout<S>(st.axis.v, st.zero_accel - new_c, position.accel - new_c);
    st.ekf.shiftTheta(wrapAngle(new_theta - old_theta));
    st.rollback.clear();
    st.reference_changed = true;
  }

  void checkMotionAxis() {
    AngleEngineState<S>& st = state_;
    if (!st.axis_valid) return;
    if (st.motion_gyro.rotation() >= params_.calibration.gyro_min_rotation &&
        axisAngleBetween<S>(st.motion_gyro.axis(), st.axis.v) > params_.calibration.slip_gyro_tolerance)
      st.slip = true;
    st.motion_gyro.reset();
  }
  void checkStopHeight(const Vector3<S>& stop) {
    if (!state_.zero_set) return;
    if (std::abs(state_.axis.v.dot(stop - state_.zero_accel)) > params_.calibration.slip_height_tolerance)
      state_.slip = true;
  }

  AngleEngineParams<S> params_;
  AngleEngineState<S> state_;
};

}  // namespace rams::core
