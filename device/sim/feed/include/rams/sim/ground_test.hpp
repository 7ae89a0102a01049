// The looped ground-test sequence the QEMU image and the host simulated device play by default: a
// surface stepped between well separated stops, so a calibration started at any time finds three
// stationary positions within one loop (~20 s), followed by measuring stops. Any three consecutive stops of
// the loop (the last one followed by the first) are at least 15° apart pairwise and span 40° or more, so
// every calibration the demo makes is a sound one (no merged stops, no small spread).
#pragma once
#include "rams/sim/motion_profile.hpp"

namespace rams::sim {

inline sim::MotionProfile groundTestProfile(double hold_s = 2.0, double rate_radps = 60 * sim::degree) {
  sim::MotionProfile profile;
  profile.loop = true;
  const double stops_deg[] = {0, 40, -40, 15, 60, -25, 25};
  for (double angle : stops_deg) profile.add({angle * sim::degree, hold_s, rate_radps, false});
  return profile;
}

// A careless operator's calibration: stops only 8° apart, so any three give no axis from gravity and the result
// is weak (the gyroscope's axis, from 16° of rotation); for trying the "accept anyway" path.
inline sim::MotionProfile closeStopsProfile(double hold_s = 2.0, double rate_radps = 60 * sim::degree) {
  sim::MotionProfile profile;
  profile.loop = true;
  const double stops_deg[] = {0, 8, 16, 24, 32, 24, 16, 8};
  for (double angle : stops_deg) profile.add({angle * sim::degree, hold_s, rate_radps, false});
  return profile;
}

}  // namespace rams::sim
