// The board's persistent settings, their defaults, and their EEPROM image (docs/protocol.md,
// "Commands"). Portable: the host twin checks the image format and the command parser.
#pragma once
#include <stddef.h>
#include <stdint.h>

#include "calibration.h"

namespace fx {

struct Settings {
  // The defaults below. Never inlined: the Uno keeps one copy of them, not one per use.
  __attribute__((noinline)) Settings() {}
  uint16_t rate_hz = 100;   // MPU-9250 output data rate: 1000 / (1 + SMPLRT_DIV), 10..1000
  uint8_t gyro_fs = 1;      // GYRO_FS_SEL 0..3 = 250, 500, 1000, 2000 dps
  uint8_t accel_fs = 1;     // ACCEL_FS_SEL 0..3 = 2, 4, 8, 16 g
  uint8_t mode_9dof = 1;    // 1: 9-DOF (6-DOF while the field is invalid), 0: 6-DOF always
  uint16_t beta_q16 = 1486;  // Madgwick beta, rad/s Q0.16 (0.02267; docs/filter.md)
  uint16_t zeta_q24 = 2536;  // gyro-bias gain zeta, rad/s^2 Q0.24 (1.511e-4), 0..0.0039
  int16_t decl_cdeg = 0;    // magnetic declination, 0.01 deg, east positive
  uint32_t baud = 115200;   // UART, applied at boot
  uint8_t stream_text = 0;  // 0: binary frames, 1: Arduino Serial Plotter text
  uint8_t raw_on = 1;       // RAW messages every raw_on-th sample (0 = off, 1..100)
  uint8_t att_on = 1;       // ATTITUDE messages every att_on-th sample (0 = off, 1..100)
  Calibration cal;          // identity: no correction
};

// EEPROM image: 'F' 'X' version length body... crc16(le) over everything before it.
constexpr uint8_t kSettingsVersion = 3;
constexpr size_t kSettingsBody = 18 + 72;  // settings, then the calibration
constexpr size_t kSettingsImage = 4 + kSettingsBody + 2;

// SMPLRT_DIV for a rate: 1000 / rate - 1 (the caller has validated the rate).
inline uint8_t smplrt_div_for(uint16_t rate_hz) {
  return static_cast<uint8_t>(1000 / rate_hz - 1);
}

void settings_encode(const Settings& s, uint8_t image[kSettingsImage]);
// True when the image is ours, of this version, and its CRC holds; *out is then filled.
bool settings_decode(const uint8_t image[kSettingsImage], Settings* out);
// True when every field is in its documented range.
bool settings_valid(const Settings& s);

}  // namespace fx
