// Every code <-> name table of the device protocol, next to the enums of device_messages.hpp: calibration
// rejection reasons, command result codes, fault codes, calibration warning bits and measurement status bits,
// each with its name (as JSON, logs and ramsctl spell it) and its sentence. codeName()/describe() read these
// tables; the dashboard gets them as JSON generated at build time from them (proto/tools/names_json.cpp).
// Freestanding: constexpr data only (the firmware includes it).
#pragma once

#include <cstddef>
#include <cstdint>

#include "rams/proto/device_messages.hpp"

namespace rams::proto {

// One code of an enumeration: its number, name and sentence. advice: what the operator can do ("" if nothing).
struct CodeEntry {
  uint8_t code;
  const char* name;
  const char* text;
  const char* advice = "";
};

// One bit of a bit set.
struct BitEntry {
  uint16_t bit;
  const char* name;
  const char* text;
};

inline constexpr CodeEntry kCalibrationRejections[] = {
    {0, "none", "accepted"},
    {1, "positions_too_close", "calibration positions are too close together",
     "The positions were too close together. Move the surface further between the stops (at least a few degrees "
     "apart) and try again."},
    {2, "too_few_stationary_samples", "too few stationary samples in a position",
     "The surface did not stay still long enough at a position. Hold it still for about two seconds at each stop."},
    {3, "axis_too_steep", "hinge axis too close to vertical to measure with gravity",
     "The hinge axis is too close to vertical for gravity to show the rotation. This mounting cannot be calibrated "
     "with gravity alone."},
    {4, "inconsistent_positions", "positions do not lie on one rotation about an axis",
     "The captured positions do not lie on one rotation about a single hinge. Check that the sensor clamp is tight "
     "and did not slip."},
    {5, "gyro_disagrees", "gyroscope axis disagrees with the accelerometer axis",
     "The gyroscope saw a rotation about a different axis than gravity did. Check the clamp and move only the "
     "surface."},
    {6, "cancelled", "calibration cancelled", "The calibration was cancelled."},
    {7, "too_few_positions", "fewer than three distinct positions captured",
     "Not enough distinct positions were captured before the calibration ended."},
    {8, "not_finished", "calibration has not finished", "The calibration did not finish in time."},
};
static_assert(std::size(kCalibrationRejections) == static_cast<size_t>(CalibrationRejectionCode::not_finished) + 1,
              "one entry per CalibrationRejectionCode");

inline constexpr CodeEntry kResultCodes[] = {
    {0, "ok", "ok"},
    {1, "unknown_command", "unknown command"},
    {2, "malformed", "malformed command payload"},
    {3, "invalid_argument", "invalid argument"},
    {4, "busy", "device busy"},
    {5, "not_calibrated", "no hinge axis set"},
    {6, "storage_error", "settings could not be stored"},
    {7, "not_supported", "not supported by this device"},
    {8, "needs_confirmation", "weak calibration result: accept it explicitly (accept anyway)"},
    {9, "no_proposal", "no calibration result is waiting for an answer"},
};
static_assert(std::size(kResultCodes) == static_cast<size_t>(ResultCode::no_proposal) + 1,
              "one entry per ResultCode");

// Fault codes start at 1. The meaning of count and detail for each is in proto/README.md (fault).
inline constexpr CodeEntry kFaultCodes[] = {
    {1, "accel_lost", "accelerometer lost"},
    {2, "gyro_lost", "gyroscope lost"},
    {3, "sample_overrun", "sensor samples lost (overrun)"},
    {4, "output_overrun", "output frames dropped (transmit queue full)"},
    {5, "watchdog_reset", "reset by watchdog"},
    {6, "brownout_reset", "reset by supply brown-out"},
    {7, "settings_corrupt", "stored settings corrupt, defaults in use"},
    {8, "sensor_saturated", "sensor saturated"},
    {9, "clock_fault", "sample timing out of tolerance"},
    {10, "angle_step", "the angle jumped while the surface was stationary"},
    {11, "settings_write_failed", "settings could not be written: the change is in use but lost at the next reset"},
};
static_assert(std::size(kFaultCodes) == static_cast<size_t>(FaultCode::settings_write_failed),
              "one entry per FaultCode (1..)");

inline constexpr BitEntry kCalibrationWarnings[] = {
    {calibration_warnings::axis_steep, "axis_steep",
     "the hinge axis is steeper than 60 degrees above the horizontal: gravity changes little as the surface turns, "
     "so angles are less accurate"},
    {calibration_warnings::gyro_axis_used, "gyro_axis_used",
     "the stops could not give an axis from gravity, so the axis comes from the gyroscope alone (about 1 degree "
     "uncertain); hold three positions at least 10 degrees apart and calibrate again"},
    {calibration_warnings::centre_poor, "centre_poor",
     "the stops were too close together to measure the accelerometer offset; the datasheet model is used"},
    {calibration_warnings::gyro_unchecked, "gyro_unchecked",
     "the moves between stops were too small to cross-check the axis with the gyroscope"},
    {calibration_warnings::positions_merged, "positions_merged",
     "two of the stops were less than 10 degrees apart and were merged; hold positions at least 10 degrees apart"},
    {calibration_warnings::spread_small, "spread_small",
     "the stops span less than 20 degrees, so the axis is poorly defined; spread the stops over 30 degrees or more"},
    {calibration_warnings::axis_uncertain, "axis_uncertain",
     "the predicted axis error is above 0.1 degree; hold each stop longer and spread them further apart"},
};
static_assert(std::size(kCalibrationWarnings) == calibration_warnings::kCount, "one entry per warning bit");

// MeasurementSample::status bits (rams::core::AngleStatus one to one, checked by tests/proto/test_core_mirror).
namespace measurement_status {
inline constexpr uint16_t axis_valid = 1u << 0;
inline constexpr uint16_t zero_set = 1u << 1;
inline constexpr uint16_t calibrating = 1u << 2;
inline constexpr uint16_t slip_suspected = 1u << 3;
inline constexpr uint16_t saturated = 1u << 4;
inline constexpr uint16_t gap = 1u << 5;
inline constexpr uint16_t input_rejected = 1u << 6;
inline constexpr uint16_t axis_steep = 1u << 7;
inline constexpr uint16_t gyro_axis_used = 1u << 8;
inline constexpr uint16_t centre_estimated = 1u << 9;
inline constexpr uint16_t awaiting_stop = 1u << 10;
inline constexpr uint16_t step_detected = 1u << 11;
inline constexpr uint16_t proposal_pending = 1u << 12;
inline constexpr uint16_t accel_refused = 1u << 13;
inline constexpr uint16_t zero_rate_refused = 1u << 14;
inline constexpr uint16_t onset_rolled_back = 1u << 15;
inline constexpr int kCount = 16;
}  // namespace measurement_status

inline constexpr BitEntry kMeasurementStatusBits[] = {
    {measurement_status::axis_valid, "axis_valid", "an axis is set: the angle means something"},
    {measurement_status::zero_set, "zero_set", "the zero reference is captured"},
    {measurement_status::calibrating, "calibrating", "a calibration is capturing positions"},
    {measurement_status::slip_suspected, "slip_suspected",
     "the gyroscope or gravity no longer fits the calibrated axis: the clamp may have slipped, re-calibrate"},
    {measurement_status::saturated, "saturated", "a sensor channel is at its range limit"},
    {measurement_status::gap, "gap", "a gap in the samples: sigma inflated"},
    {measurement_status::input_rejected, "input_rejected", "the sample was not finite or out of time order: ignored"},
    {measurement_status::axis_steep, "axis_steep", "the axis is steep: angles are less accurate"},
    {measurement_status::gyro_axis_used, "gyro_axis_used", "the axis comes from the gyroscope, not from gravity"},
    {measurement_status::centre_estimated, "centre_estimated", "the accelerometer offset is in the model"},
    {measurement_status::awaiting_stop, "awaiting_stop",
     "an axis, but no angle until the next stop: angle and sigma are meaningless"},
    {measurement_status::step_detected, "step_detected",
     "the reading moved by more than 5 sigma within one sample while stationary"},
    {measurement_status::proposal_pending, "proposal_pending", "a calibration result waits for accept or discard"},
    {measurement_status::accel_refused, "accel_refused",
     "an accelerometer update was refused (stationary: off the gravity circle, beyond the innovation gate or a slow "
     "onset in the rate; "
     "moving: the hinge's lever-arm model did not fit, or the window saturated): the gyroscope carries the angle"},
    {measurement_status::zero_rate_refused, "zero_rate_refused",
     "stationary, but the gyro bias update was refused (the stop's rate is beyond the gyro's bias or the gate)"},
    {measurement_status::onset_rolled_back, "onset_rolled_back",
     "a stop ended (or its rate showed a slow onset) and its last updates were undone because the move had begun "
     "earlier: the angle may step"},
};
static_assert(std::size(kMeasurementStatusBits) == measurement_status::kCount, "one entry per status bit");

// Each table is in code order (entry i has code i, from 1 for faults; bit i for bit sets), so lookups index it.
template <size_t N>
constexpr bool inCodeOrder(const CodeEntry (&table)[N], unsigned first) {
  for (size_t i = 0; i < N; ++i) {
    if (table[i].code != first + i) return false;
  }
  return true;
}
template <size_t N>
constexpr bool inBitOrder(const BitEntry (&table)[N]) {
  for (size_t i = 0; i < N; ++i) {
    if (table[i].bit != (1u << i)) return false;
  }
  return true;
}
static_assert(inCodeOrder(kCalibrationRejections, 0) && inCodeOrder(kResultCodes, 0) && inCodeOrder(kFaultCodes, 1));
static_assert(inBitOrder(kCalibrationWarnings) && inBitOrder(kMeasurementStatusBits));

// The entry of a code, nullptr for one this version does not name.
template <size_t N>
constexpr const CodeEntry* findCode(const CodeEntry (&table)[N], unsigned code) {
  const unsigned first = table[0].code;
  return code >= first && code - first < N ? &table[code - first] : nullptr;
}
// The entry of a single bit, nullptr for a bit this version does not name (or not exactly one bit).
template <size_t N>
constexpr const BitEntry* findBit(const BitEntry (&table)[N], uint16_t bit) {
  for (size_t i = 0; i < N; ++i) {
    if (table[i].bit == bit) return &table[i];
  }
  return nullptr;
}

// Names as JSON messages, logs and ramsctl write them, with the fallback these use for a code a newer device may
// send that this version does not name.
constexpr const char* resultName(uint8_t code) {
  const CodeEntry* entry = findCode(kResultCodes, code);
  return entry ? entry->name : "device_error";
}
constexpr const char* rejectionName(CalibrationRejectionCode code) {
  const CodeEntry* entry = findCode(kCalibrationRejections, static_cast<unsigned>(code));
  return entry ? entry->name : "unknown";
}
constexpr const char* faultName(FaultCode code) {
  const CodeEntry* entry = findCode(kFaultCodes, static_cast<unsigned>(code));
  return entry ? entry->name : "unknown";
}

}  // namespace rams::proto
