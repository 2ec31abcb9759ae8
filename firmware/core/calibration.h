// Sensor calibration applied on the board, in integer arithmetic, in the MPU-9250's chip
// axes (the host fits it there: host/fixahrs/calibration.py).
//
//   accel_cal = Ma (accel_raw - oa)                    (six-position fit, thesis 2.3)
//   gyro_cal  = gyro_raw - bg - Gs accel_cal           (bias, g-sensitivity)
//   mag_cal   = Mm (mag_adj - hm)                      (hard iron hm, soft iron Mm)
//
// Stored values are in physical units, independent of the full-scale range; apply()
// works on counts, with the per-range constants computed once by calibration_prepare().
#pragma once
#include <stdint.h>

namespace fx {

// One Q1.14 3x3 matrix: 16384 = 1.0, range [-2, 2), resolution 6.1e-5.
struct Matrix3Q14 {
  int16_t m[9];  // row-major
};

constexpr int16_t kQ14One = 16384;
constexpr int16_t kMaxGsensMdpsG = 1000;

// The default is no correction: every offset and g-sensitivity 0, both matrices identity.
struct Calibration {
  // Out of line, a loop: member initializers made the Uno write each field and copy the
  // identity twice from RAM (98 B of code and 18 of .data).
  __attribute__((noinline)) Calibration();
  int16_t gyro_bias_mdps[3];     // 0.001 deg/s, +-32.8 deg/s
  int16_t gyro_gsens_mdps_g[9];  // 0.001 (deg/s)/g, row-major, +-1.000
  int16_t accel_offset_e4g[3];   // 0.1 mg, +-3.28 g
  Matrix3Q14 accel;
  int16_t mag_offset_cut[3];     // 0.01 uT, +-328 uT (hard iron)
  Matrix3Q14 mag;                // soft iron
};

// Per-range constants: offsets in counts and g-sensitivity in counts per count.
struct CalibrationCounts {
  int16_t gyro_bias[3];
  int16_t accel_offset[3];
  int16_t mag_offset[3];       // AK8963 16-bit counts (0.15 uT)
  int16_t gsens_q16[9];        // gyro counts per accel count, Q0.16
  bool has_gsens;
};

// Each matrix row's sum of |m| must stay below 4.0, so the Q1.14 products cannot overflow.
bool matrix_valid(const Matrix3Q14& a);
// Also checks |g-sensitivity| <= 1 (deg/s)/g (the MPU-9250's is about 0.1, PS 3.1).
bool calibration_valid(const Calibration& c);

// gyro_fs / accel_fs: the register codes 0..3.
void calibration_prepare(const Calibration& c, uint8_t gyro_fs, uint8_t accel_fs,
                         CalibrationCounts* out);

// In place, chip axes, saturating to int16. mag in AK8963 16-bit counts after ASA, or
// null to leave the field out: the app calibrates a field once, when it is new, with
// calibration_apply_field (the field's part of calibration_apply).
void calibration_apply(const Calibration& c, const CalibrationCounts& k, int16_t accel[3],
                       int16_t gyro[3], int16_t mag[3]);
void calibration_apply_field(const Calibration& c, const CalibrationCounts& k, int16_t mag[3]);

// What the app feeds the filter, in one step: the accelerometer's and the gyro's counts as
// the MPU-9250 sends them (three big-endian int16 each, RM registers 59..64 and 67..72),
// calibrated (calibration_apply) and turned into body axes (chip_to_body, core/axes.h).
void calibration_apply_body(const Calibration& c, const CalibrationCounts& k,
                            const uint8_t accel_be[6], const uint8_t gyro_be[6], int16_t accel[3],
                            int16_t gyro[3]);

}  // namespace fx
