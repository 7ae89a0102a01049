// Compiled for the Cortex-M4F (no heap, exceptions or RTTI) by the firmware build and by the host ctest
// sim.target_compile: proves the simulator headers stay embeddable.
#include "rams/sim/simulator.hpp"

namespace rams::sim {

template class ImuSimulator<float>;

// Something the linker cannot drop, so that the whole stepping path is compiled.
float targetCheckFirstAngle(uint64_t seed) {
  static const MotionProfile profile = MotionProfile::section7();
  ImuSimulator<float> simulator(Mounting{}, SensorErrorModel::adxl355Bmi088(), profile, seed);
  SimSample<float> sample;
  simulator.next(sample);
  return sample.theta_true + sample.imu.accel.x();
}

}  // namespace rams::sim
