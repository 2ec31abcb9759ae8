// MPU-9250 driver: identify, configure with read-back verification, read samples.
// Portable: it speaks only to fx::Bus.
#pragma once
#include <stdint.h>

#include "bus.h"

namespace fx {

enum class ImuKind : uint8_t { kUnknown = 0, kMpu9250, kMpu9255 };

enum class SensorError : uint8_t {
  kNone = 0,
  kNack,       // the device did not answer its address
  kWrongId,    // it answered with an unexpected WHO_AM_I / WIA
  kVerify,     // a configuration register read back differently
  kBus,        // a transfer failed (timeout, bus error)
};

// A bus result as a sensor error: no ACK to the address means the device is absent.
inline SensorError from_bus(BusResult r) {
  if (r == BusResult::kOk) return SensorError::kNone;
  if (r == BusResult::kNackAddress) return SensorError::kNack;
  return SensorError::kBus;
}

// The configuration, as register codes. No defaults here: the app derives every field from
// its settings before the first configure() (app.cpp, apply_sensor_settings), whose
// defaults give 100 Hz output, DLPF 41 Hz (gyro) and 44.8 Hz (accel) for that rate's 50 Hz
// Nyquist band, +-500 dps, +-4 g: the codes in the comments. (Initializers made the Uno
// write them at start-up, only to be overwritten.)
struct Mpu9250Config {
  uint8_t smplrt_div;  // 9: 1 kHz / (1 + 9) = 100 Hz
  uint8_t dlpf_cfg;    // CONFIG DLPF_CFG, 3: 41 Hz gyro bandwidth, 1 kHz internal rate
  uint8_t accel_dlpf;  // ACCEL_CONFIG2 A_DLPFCFG, 3: 44.8 Hz
  uint8_t gyro_fs;     // 0..3 = 250, 500, 1000, 2000 dps (1)
  uint8_t accel_fs;    // 0..3 = 2, 4, 8, 16 g (1)
};

struct Mpu9250Sample {
  int16_t accel[3];  // chip axes, counts
  int16_t temp;      // TEMP_OUT
  int16_t gyro[3];   // chip axes, counts
};

class Mpu9250 {
 public:
  explicit Mpu9250(uint8_t addr7) : addr_(addr7) {}

  // Reads WHO_AM_I; accepts the MPU-9250 (0x71) and the MPU-9255 (0x73).
  SensorError probe();
  // Resets the chip and writes the whole configuration, each register read back and compared.
  // Ends with the AK8963 reachable (I2C bypass) and the data-ready interrupt enabled.
  SensorError configure(const Mpu9250Config& config);
  // A sample from the 14-byte burst from ACCEL_XOUT_H (mpu9250_regs.h: kSampleBytes),
  // which the app reads in the background (hal/avr/twi.h, the prefetch).
  static void parse_sample(const uint8_t* bytes, Mpu9250Sample* out);
  // Re-reads one configuration register per call, round robin, and reports whether it still
  // holds what configure() wrote: a chip that reset itself (brown-out) fails this check.
  SensorError check_next();

  ImuKind kind() const { return kind_; }
  uint8_t who_am_i() const { return who_am_i_; }
  uint8_t address() const { return addr_; }

 private:
  struct Checked {
    uint8_t reg;
    uint8_t value;
  };
  static constexpr uint8_t kChecked = 10;

  SensorError write_checked(uint8_t reg, uint8_t value);

  uint8_t addr_;
  // The firmware's one Mpu9250 is in static storage (app/app.h): these start at zero
  // (kUnknown, none checked), which initializers would only write again at start-up.
  ImuKind kind_;
  uint8_t who_am_i_;
  Checked checked_[kChecked];
  uint8_t n_checked_;
  uint8_t check_index_;
};

}  // namespace fx
