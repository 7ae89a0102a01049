// Feeds the register-level chip models on a simulated SPI bus from rams::sim, one IMU sample per
// 1 kHz tick, so that the real drivers read simulated physics (QEMU image and host simulated device).
// Frame B is the chips' frame here (identity mounting); a stuck or silent sensor can be injected.
#pragma once
#include <Eigen/Geometry>  // cross(): rams/sim/simulator.hpp uses it but includes only Eigen/Core
#include <cstdint>

#include "rams/drivers/models/simulated_bus.hpp"
#include "rams/sim/simulator.hpp"

namespace rams::sim {

class SensorFeed {
 public:
  SensorFeed(drivers::models::SimulatedSpiBus& bus, const sim::MotionProfile& profile,
             const sim::Mounting& mounting = {}, uint64_t seed = 1)
      : bus_(bus), simulator_(mounting, sim::SensorErrorModel::adxl355Bmi088(), profile, seed) {}

  // Next simulated sample into the chip registers; the bus clock follows the device clock.
  void step(uint64_t now_us) {
    if (now_us > bus_.nowMicroseconds()) bus_.advance(now_us - bus_.nowMicroseconds());
    if (!simulator_.next(last_)) return;  // end of a non-looping profile: the sensors hold their last value
    const auto& accel = last_.imu.accel;
    const auto& gyro = last_.imu.gyro;
    bus_.adxl355.setAcceleration(accel.x(), accel.y(), accel.z());
    bus_.bmi088.setAcceleration(accel.x(), accel.y(), accel.z());
    bus_.bmi088.setAngularRate(gyro.x(), gyro.y(), gyro.z());
  }
  const sim::SimSample<float>& last() const { return last_; }
  const sim::ImuSimulator<float>& simulator() const { return simulator_; }

 private:
  drivers::models::SimulatedSpiBus& bus_;
  sim::ImuSimulator<float> simulator_;
  sim::SimSample<float> last_{};
};

}  // namespace rams::sim
