#include <gtest/gtest.h>

#include "rams/drivers/adxl355.hpp"
#include "rams/drivers/bmi088.hpp"
#include "rams/drivers/models/simulated_bus.hpp"

namespace rams::test {
namespace {
using drivers::SensorStatus;
using drivers::models::Adxl355Model;
using drivers::models::Bmi088Model;
using drivers::models::SimulatedSpiBus;

TEST(Adxl355Driver, InitConfiguresRangeAndFilterInStandbyThenMeasures) {
  SimulatedSpiBus bus;
  drivers::Adxl355 sensor(bus);
  ASSERT_EQ(sensor.init({.range_code = 2, .filter_code = 2}), SensorStatus::none);
  EXPECT_EQ(bus.adxl355.rangeCode(), 2);
  EXPECT_EQ(bus.adxl355.filterCode(), 2);
  EXPECT_TRUE(bus.adxl355.measuring());
}

TEST(Adxl355Driver, ReadsTwentyBitSignedDataInMetresPerSecondSquared) {
  SimulatedSpiBus bus;
  drivers::Adxl355 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);
  bus.adxl355.setAcceleration(1.0f, -9.80665f, 0.25f);
  drivers::Triple acceleration;
  int32_t raw[3];
  ASSERT_EQ(sensor.read(acceleration, raw), SensorStatus::none);
  EXPECT_NEAR(acceleration.x, 1.0f, 4e-5f);
  EXPECT_NEAR(acceleration.y, -9.80665f, 4e-5f);
  EXPECT_NEAR(acceleration.z, 0.25f, 4e-5f);
  EXPECT_EQ(raw[1], -256410);  // -1 g at 3.9 µg/LSB
}

TEST(Adxl355Driver, SaturatesAtFullScaleInsteadOfWrapping) {
  SimulatedSpiBus bus;
  drivers::Adxl355 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);  // ±2 g
  bus.adxl355.setAcceleration(40.0f, -40.0f, 0);
  drivers::Triple acceleration;
  ASSERT_EQ(sensor.read(acceleration), SensorStatus::none);
  EXPECT_GT(acceleration.x, 19.9f);
  EXPECT_LT(acceleration.y, -19.9f);
}

TEST(Adxl355Driver, WrongIdentityIsRejected) {
  SimulatedSpiBus bus;
  bus.adxl355.setIdentity(0xAD, 0x1D, 0xEC);
  drivers::Adxl355 sensor(bus);
  EXPECT_EQ(sensor.init(), SensorStatus::wrong_id);
  drivers::Triple acceleration;
  EXPECT_EQ(sensor.read(acceleration), SensorStatus::not_initialised);
}

TEST(Adxl355Driver, ChipThatStopsAnsweringIsDetected) {
  SimulatedSpiBus bus;
  drivers::Adxl355 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);
  EXPECT_EQ(sensor.checkAlive(), SensorStatus::none);
  bus.adxl355.setFault(Adxl355Model::Fault::silent);
  EXPECT_EQ(sensor.checkAlive(), SensorStatus::not_responding);
  EXPECT_EQ(sensor.init(), SensorStatus::wrong_id);
}

TEST(Adxl355Driver, BusFailureIsReported) {
  SimulatedSpiBus bus;
  bus.setBusBroken(true);
  drivers::Adxl355 sensor(bus);
  EXPECT_EQ(sensor.init(), SensorStatus::bus_error);
}

TEST(Bmi088Driver, InitSwitchesAccelerometerToSpiAndPowersItUp) {
  SimulatedSpiBus bus;
  drivers::Bmi088 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);
  EXPECT_TRUE(bus.bmi088.accelInSpiMode());
  EXPECT_TRUE(bus.bmi088.accelActive());
  EXPECT_EQ(bus.bmi088.accelRegister(0x40), 0xAC);
  EXPECT_EQ(bus.bmi088.gyroRegister(0x0F), 2);
  EXPECT_EQ(bus.bmi088.gyroRegister(0x10) & 0x7F, 0x02);
  // The soft resets need their time: 1 ms (accelerometer) and 30 ms (gyroscope) at least.
  EXPECT_GE(bus.nowMicroseconds(), 31000u);
}

TEST(Bmi088Driver, ReadsGyroAndAccelWithTheAccelerometerDummyByte) {
  SimulatedSpiBus bus;
  drivers::Bmi088 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);
  bus.bmi088.setAngularRate(0.5f, -1.0f, 0.01f);
  bus.bmi088.setAcceleration(0, 0, 9.80665f);
  drivers::Triple rate, acceleration;
  ASSERT_EQ(sensor.readGyro(rate), SensorStatus::none);
  ASSERT_EQ(sensor.readAccel(acceleration), SensorStatus::none);
  const float gyro_lsb = 500.0f / 32768.0f * 0.0174533f;
  EXPECT_NEAR(rate.x, 0.5f, gyro_lsb);
  EXPECT_NEAR(rate.y, -1.0f, gyro_lsb);
  EXPECT_NEAR(rate.z, 0.01f, gyro_lsb);
  EXPECT_NEAR(acceleration.z, 9.80665f, 0.002f);
  EXPECT_NEAR(acceleration.x, 0.0f, 0.002f);
}

TEST(Bmi088Driver, WrongGyroIdentityIsRejected) {
  SimulatedSpiBus bus;
  bus.bmi088.setIdentity(0x1E, 0x0E);
  drivers::Bmi088 sensor(bus);
  EXPECT_EQ(sensor.init(), SensorStatus::wrong_id);
}

TEST(Bmi088Driver, WrongAccelerometerIdentityIsRejected) {
  SimulatedSpiBus bus;
  bus.bmi088.setIdentity(0x1A, 0x0F);
  drivers::Bmi088 sensor(bus);
  EXPECT_EQ(sensor.init(), SensorStatus::wrong_id);
}

TEST(Bmi088Driver, ChipThatStopsAnsweringIsDetected) {
  SimulatedSpiBus bus;
  drivers::Bmi088 sensor(bus);
  ASSERT_EQ(sensor.init(), SensorStatus::none);
  EXPECT_EQ(sensor.checkAlive(), SensorStatus::none);
  bus.bmi088.setFault(Bmi088Model::Fault::silent);
  EXPECT_EQ(sensor.checkAlive(), SensorStatus::not_responding);
}

TEST(Bmi088Model, IgnoresTheFirstSpiTransactionAfterPowerUp) {
  // A driver that skipped the dummy read would read junk instead of the chip ID.
  SimulatedSpiBus bus;
  bus.advance(2000);
  const uint8_t transmit[3] = {0x80, 0, 0};
  uint8_t receive[3];
  bus.transfer(drivers::ChipSelect::bmi088_accel, transmit, receive, 3);
  EXPECT_NE(receive[2], 0x1E);
  bus.transfer(drivers::ChipSelect::bmi088_accel, transmit, receive, 3);
  EXPECT_EQ(receive[2], 0x1E);
}

}  // namespace
}  // namespace rams::test
