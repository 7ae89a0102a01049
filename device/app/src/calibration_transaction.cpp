// The calibration as a transaction, on the device: progress while stops are captured, the result proposed
// (nothing stored or used yet), then accepted (stored, in use), discarded, or expired.
#include "rams/app/application.hpp"

namespace rams::app {
using proto::ResultCode;

void Application::reportCalibration() {
  const core::CalibrationProgress<float> progress = engine_.calibrationProgress();
  if (progress.active) {
    calibration_active_ = true;
    proto::CalibrationProgress message;
    message.positions_captured = progress.positions_captured;
    message.positions_needed = progress.positions_needed;
    message.flags = static_cast<uint8_t>((progress.stationary ? proto::progress_flags::stationary : 0) |
                                         proto::progress_flags::active);
    const bool changed = message.positions_captured != last_progress_.positions_captured ||
                         message.positions_needed != last_progress_.positions_needed ||
                         message.flags != last_progress_.flags;
    if (changed || now_us_ - last_progress_us_ >= 500000) {
      if (send(message, now_us_)) {
        last_progress_ = message;
        last_progress_us_ = now_us_;
      }
    }
    return;
  }
  if (!calibration_active_) return;
  calibration_active_ = false;
  last_progress_ = {};
  // Nothing is stored yet: an axis found is a proposal, answered by accept_calibration or discard_calibration.
  const bool proposed = engine_.proposalPending();
  if (proposed) proposal_since_us_ = now_us_;
  sendCalibrationResult(proposed ? proto::CalibrationState::proposed : proto::CalibrationState::rejected,
                        settings_.zero_valid ? proto::ZeroAction::kept : proto::ZeroAction::set_at_first_position);
  sendHello();
}

void Application::sendCalibrationResult(proto::CalibrationState state, proto::ZeroAction zero_action) {
  const core::CalibrationResult<float>& result = engine_.calibrationResult();
  proto::CalibrationResult message;
  message.accepted = result.accepted ? 1 : 0;
  message.reason = static_cast<proto::CalibrationRejectionCode>(result.reason);
  message.positions_used = result.axis.positions_used;
  message.warnings = result.warnings;
  for (int i = 0; i < 3; ++i) {
    message.axis[i] = result.axis.v[i];
    message.centre[i] = result.axis.centre[i];
  }
  message.plane_residual_mps2 = result.axis.plane_residual;
  message.spread_rad = result.axis.spread;
  message.elevation_rad = result.axis.elevation;
  message.gyro_axis_angle_rad = result.axis.gyro_axis_angle;
  message.axis_sigma_rad = result.axis.axis_sigma;
  message.state = state;
  message.zero_action = zero_action;
  send(message, now_us_);
}

// A proposal nobody answers (a lost link, a closed laptop) must not wait for ever: the previous axis stays.
void Application::expireProposal() {
  if (engine_.proposalPending() && now_us_ - proposal_since_us_ >= proto::kProposalTimeoutUs)
    discardProposal(proto::CalibrationState::expired);
}

void Application::discardProposal(proto::CalibrationState state) {
  engine_.discardProposal();
  sendCalibrationResult(state, proto::ZeroAction::kept);
  sendHello();
}

void Application::acceptCalibration(const proto::DecodedFrame& frame) {
  proto::AcceptCalibration command;
  if (!proto::decodePayload(frame, command)) return nack(frame, ResultCode::malformed);
  if (!engine_.proposalPending()) return nack(frame, ResultCode::no_proposal);
  const core::CalibrationResult<float>& result = engine_.calibrationResult();
  if ((result.warnings & core::weak_calibration_warnings) && !(command.flags & proto::accept_flags::accept_weak))
    return nack(frame, ResultCode::needs_confirmation);
  // Stored first: if the flash fails, the proposal still waits and nothing changed.
  const bool reset_zero = (command.flags & proto::accept_flags::reset_zero) || !settings_.zero_valid;
  const Settings previous = settings_;
  settings_.axis_valid = 1;
  for (int i = 0; i < 3; ++i) {
    settings_.axis[i] = result.axis.v[i];
    settings_.centre[i] = result.axis.centre[i];
  }
  if (reset_zero) {
    const core::Vector3<float>& first = engine_.state().calibration_positions.items[0].accel;
    settings_.zero_valid = 1;
    settings_.zero_source = static_cast<uint32_t>(proto::ZeroSource::calibration);
    for (int i = 0; i < 3; ++i) settings_.zero_reference[i] = first[i];
  }
  if (!persist()) {
    settings_ = previous;
    return nack(frame, ResultCode::storage_error);
  }
  ack(frame);
  bool zero_moved = false;
  engine_.acceptProposal(reset_zero, zero_moved);
  // A set_zero still waiting for its stop goes on, and is stored when final.
  if (reset_zero && !engine_.zeroPending()) zero_save_pending_ = false;
  sendCalibrationResult(proto::CalibrationState::applied,
                        zero_moved ? proto::ZeroAction::set_at_first_position : proto::ZeroAction::kept);
  sendHello();
}

}  // namespace rams::app
