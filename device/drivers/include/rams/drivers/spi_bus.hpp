// The small SPI bus interface the sensor drivers are written against. The STM32 board implements it
// with SPI1 and GPIO chip selects; tests and the simulated device implement it with register-level
// models of the chips.
#pragma once
#include <cstddef>
#include <cstdint>

namespace rams::drivers {

enum class ChipSelect : uint8_t { adxl355, bmi088_accel, bmi088_gyro };

class SpiBus {
 public:
  // One transaction with the chip selected for its whole length: `size` bytes out of `transmit`,
  // `size` bytes into `receive` (full duplex). Returns false when the bus itself failed (timeout).
  virtual bool transfer(ChipSelect chip, const uint8_t* transmit, uint8_t* receive, size_t size) = 0;
  virtual void delayMicroseconds(uint32_t microseconds) = 0;

 protected:
  ~SpiBus() = default;
};

}  // namespace rams::drivers
