// AK8963 magnetometer driver (reached through the MPU-9250's I2C bypass).
// Portable: it speaks only to fx::Bus.
#pragma once
#include <stdint.h>

#include "bus.h"
#include "mpu9250.h"  // SensorError

namespace fx {

struct Ak8963Sample {
  int16_t field[3];  // die axes, counts, before the ASA adjustment
  uint8_t st1;
  uint8_t st2;
};

class Ak8963 {
 public:
  // (asa_ by a loop: an initializer list made the Uno copy it from RAM, which cost more)
  Ak8963() {
    for (uint8_t i = 0; i < 3; ++i) asa_[i] = 128;
  }

  // Checks WIA, reads the fuse-ROM sensitivity adjustment (ASA) and starts 16-bit
  // continuous measurement mode 2 (100 Hz). The CNTL1 write is read back.
  SensorError configure();
  // A sample from the burst of ST1, the three axes and ST2 (ak8963_regs.h: kReadBytes from
  // ST1; reading ST2 releases the data registers for the next measurement, AK 6.4.3.2),
  // which the app reads in the background with the MPU-9250's (hal/avr/twi.h).
  static void parse(const uint8_t* bytes, Ak8963Sample* out);

  const uint8_t* asa() const { return asa_; }
  uint8_t cntl1() const { return cntl1_; }

 private:
  SensorError set_mode(uint8_t cntl1);

  uint8_t asa_[3];  // 128 = no adjustment
  uint8_t cntl1_;  // (in static storage, app/app.h: zero at start)
};

}  // namespace fx
