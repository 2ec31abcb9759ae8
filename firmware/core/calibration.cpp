#include "calibration.h"

#include "axes.h"
#include "fx_math.h"  // dot3, hi16, sat16
#if defined(__AVR__)
#include "core/avr/calibration_avr.h"
#endif

namespace fx {

namespace {

// round(a * b / d), half away from zero, for the few constants computed at configuration
// time (divisions are fine there, never per sample). |a * b| must fit an int32.
// Out of line (as is scale16): calibration_prepare calls them a dozen times. d > 0: its
// half is a shift (d / 2 of a variable would cost the AVR one more 32-bit division).
__attribute__((noinline)) int32_t scale_round(int32_t a, int32_t b, int32_t d) {
  const int32_t p = a * b;
  const int32_t half = d >> 1;
  return p >= 0 ? (p + half) / d : -((-p + half) / d);
}

__attribute__((noinline)) int16_t scale16(int32_t a, int32_t b, int32_t d) {
  return sat16(scale_round(a, b, d));
}

// Counts per unit, times ten to keep 32.8 and 65.5 exact (MPU-9250 PS 3.1, 3.2). 16-bit:
// 16 B of RAM and flash less than int32 tables.
const uint16_t kGyroLsbPerDpsX10[4] = {1310, 655, 328, 164};
const uint16_t kAccelLsbPerG[4] = {16384, 8192, 4096, 2048};

// out = M v, Q1.14 matrix times counts, rounded and saturated. v is within int16 and each
// row of M has sum |m| < 4.0 (calibration_valid), so the int32 sum cannot overflow.
#if !defined(__AVR__)
void mul_q14(const Matrix3Q14& a, const int16_t v[3], int16_t out[3]) {
  for (uint8_t r = 0; r < 3; ++r) {
    const int32_t acc = (1L << 13) + dot3(a.m + 3 * r, v);  // exact 16 x 16, rounding
    // acc >> 14 as the high word times 4 plus two bits: no 14-step shift loop on the AVR
    out[r] = sat16(static_cast<int32_t>(hi16(acc)) * 4 + (static_cast<uint16_t>(acc) >> 14));
  }
}
#endif

}  // namespace

Calibration::Calibration() {
  int16_t* const v = gyro_bias_mdps;  // the 36 int16 in their order (settings.cpp)
  for (uint8_t i = 0; i < 36; ++i) v[i] = 0;
  for (uint8_t i = 0; i < 9; i += 4) accel.m[i] = mag.m[i] = kQ14One;
}

bool matrix_valid(const Matrix3Q14& a) {
  for (uint8_t r = 0; r < 3; ++r) {
    int32_t sum = 0;
    for (uint8_t c = 0; c < 3; ++c) {
      const int16_t m = a.m[3 * r + c];
      sum += m < 0 ? -static_cast<int32_t>(m) : m;
    }
    if (sum >= 4L * kQ14One) return false;
  }
  return true;
}

bool calibration_valid(const Calibration& c) {
  for (uint8_t i = 0; i < 9; ++i) {
    if (c.gyro_gsens_mdps_g[i] > kMaxGsensMdpsG || c.gyro_gsens_mdps_g[i] < -kMaxGsensMdpsG) {
      return false;
    }
  }
  return matrix_valid(c.accel) && matrix_valid(c.mag);
}

void calibration_prepare(const Calibration& c, uint8_t gyro_fs, uint8_t accel_fs,
                         CalibrationCounts* out) {
  const int32_t g10 = kGyroLsbPerDpsX10[gyro_fs & 3];
  const int32_t a1 = kAccelLsbPerG[accel_fs & 3];
  out->has_gsens = false;
  for (uint8_t i = 0; i < 3; ++i) {
    out->gyro_bias[i] = scale16(c.gyro_bias_mdps[i], g10, 10000);
    out->accel_offset[i] = scale16(c.accel_offset_e4g[i], a1, 10000);
    out->mag_offset[i] = scale16(c.mag_offset_cut[i], 1, 15);  // 0.15 uT/LSB
  }
  for (uint8_t i = 0; i < 9; ++i) {
    // (mdps/g) (LSB/dps) / (LSB/g) in Q16: gyro counts per accel count. With 65536 / a1 =
    // 2^(2 + accel_fs) and 10000 = 16 * 625:  G g10 2^(2 + fs) / 10000 = G g10 2^fs / 2500.
    // |G| <= 1000 mdps/g keeps G g10 2^fs below 1.1e7 and the result below 4,200.
    out->gsens_q16[i] = static_cast<int16_t>(
        scale_round(static_cast<int32_t>(c.gyro_gsens_mdps_g[i]) * g10, 1L << (accel_fs & 3), 2500));
    if (out->gsens_q16[i] != 0) out->has_gsens = true;
  }
}

#if defined(__AVR__)
// The assembly's view of the two structures (core/avr/calibration_avr.h).
static_assert(__builtin_offsetof(Calibration, accel) == C_ACCEL_M &&
                  __builtin_offsetof(Calibration, mag) == C_MAG_M &&
                  __builtin_offsetof(CalibrationCounts, gyro_bias) == K_GBIAS &&
                  __builtin_offsetof(CalibrationCounts, accel_offset) == K_AOFF &&
                  __builtin_offsetof(CalibrationCounts, mag_offset) == K_MOFF &&
                  __builtin_offsetof(CalibrationCounts, gsens_q16) == K_GSENS &&
                  __builtin_offsetof(CalibrationCounts, has_gsens) == K_HAS_GSENS,
              "the offsets of core/avr/calibration_avr.h");
#endif

// On AVR the same integers come from core/avr/calibration_avr.S (tests/test_twin.py
// compares the two bit for bit); this is the definition, and what the host runs.
void calibration_apply(const Calibration& c, const CalibrationCounts& k, int16_t accel[3],
                       int16_t gyro[3], int16_t mag[3]) {
#if defined(__AVR__)
  // through the sample's assembly, which takes the counts big-endian (the app calls
  // calibration_apply_body; this is for the tests, core/avr/calibration_avr.S)
  uint8_t be[12];
  for (uint8_t i = 0; i < 3; ++i) {
    be[2 * i] = static_cast<uint8_t>(static_cast<uint16_t>(accel[i]) >> 8);
    be[2 * i + 1] = static_cast<uint8_t>(accel[i]);
    be[6 + 2 * i] = static_cast<uint8_t>(static_cast<uint16_t>(gyro[i]) >> 8);
    be[7 + 2 * i] = static_cast<uint8_t>(gyro[i]);
  }
  fx_avr_calibrate_chip(&c, &k, be, be + 6, accel, gyro);
#else
  int16_t v[3];
  for (uint8_t i = 0; i < 3; ++i) v[i] = sat16(static_cast<int32_t>(accel[i]) - k.accel_offset[i]);
  mul_q14(c.accel, v, accel);
  for (uint8_t r = 0; r < 3; ++r) {
    int32_t g = static_cast<int32_t>(gyro[r]) - k.gyro_bias[r];
    if (k.has_gsens) {
      // |gsens_q16| < 4,200, so three products fit an int32
      g -= hi16((1L << 15) + dot3(k.gsens_q16 + 3 * r, accel));
    }
    gyro[r] = sat16(g);
  }
#endif
  if (mag) calibration_apply_field(c, k, mag);
}

void calibration_apply_field(const Calibration& c, const CalibrationCounts& k, int16_t mag[3]) {
#if defined(__AVR__)
  fx_avr_calibrate_field(&c, &k, mag);
#else
  int16_t v[3];
  for (uint8_t i = 0; i < 3; ++i) v[i] = sat16(static_cast<int32_t>(mag[i]) - k.mag_offset[i]);
  mul_q14(c.mag, v, mag);
#endif
}

// On AVR core/avr/calibration_avr.S (tests/test_twin.py compares the two bit for bit).
void calibration_apply_body(const Calibration& c, const CalibrationCounts& k,
                            const uint8_t accel_be[6], const uint8_t gyro_be[6], int16_t accel[3],
                            int16_t gyro[3]) {
#if defined(__AVR__)
  fx_avr_calibrate_body(&c, &k, accel_be, gyro_be, accel, gyro);
#else
  for (uint8_t i = 0; i < 3; ++i) {
    accel[i] = static_cast<int16_t>((accel_be[2 * i] << 8) | accel_be[2 * i + 1]);
    gyro[i] = static_cast<int16_t>((gyro_be[2 * i] << 8) | gyro_be[2 * i + 1]);
  }
  calibration_apply(c, k, accel, gyro, nullptr);
  chip_to_body_in_place(accel);
  chip_to_body_in_place(gyro);
#endif
}

}  // namespace fx
