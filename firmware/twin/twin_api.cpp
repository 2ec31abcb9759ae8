// The host twin of firmware/core: extern "C" wrappers over the very sources the firmware
// compiles, built by firmware/twin/Makefile into build/host/libfixahrs_twin.so and loaded
// by host/fixahrs/twin.py (ctypes). Vectorised entry points run n samples per call.
// Nothing here computes anything itself; it only moves arrays in and out of the core.
#include <string.h>
#include <stddef.h>
#include <stdint.h>

#include "core/ahrs_fx.h"
#include "core/calibration.h"
#include "core/axes.h"
#include "core/fx_math.h"

extern "C" {

// Bumped when a signature below changes; twin.py checks it.
int fxt_api_version(void) { return 1; }

size_t fxt_state_size(void) { return sizeof(fx::AhrsFx); }

// settings: gyro_fs, accel_fs, beta_q16, zeta_q24, accel_rejection_mg, declination_deg_q16
void fxt_default_settings(int32_t out[6]) {
  fx::AhrsFxSettings c;
  fx::ahrs_fx_default_settings(&c);
  out[0] = c.gyro_fs;
  out[1] = c.accel_fs;
  out[2] = c.beta_q16;
  out[3] = c.zeta_q24;
  out[4] = c.accel_rejection_mg;
  out[5] = c.declination_deg_q16;
}

void fxt_init(void* state, const int32_t settings[6]) {
  fx::AhrsFxSettings c;
  c.gyro_fs = static_cast<uint8_t>(settings[0]);
  c.accel_fs = static_cast<uint8_t>(settings[1]);
  c.beta_q16 = static_cast<uint16_t>(settings[2]);
  c.zeta_q24 = static_cast<uint16_t>(settings[3]);
  c.accel_rejection_mg = static_cast<uint16_t>(settings[4]);
  c.declination_deg_q16 = settings[5];
  fx::ahrs_fx_init(static_cast<fx::AhrsFx*>(state), &c);
}

// n samples: gyro, accel, mag (n x 3 int16, body axes), mag_valid (n), dt_us (n).
// Outputs (any may be NULL): q_q30 (n x 4), ypr_deg_q16 (n x 3), flags (n),
// gyro_bias_q16 (n x 3).
void fxt_update_many(void* state, size_t n, const int16_t* gyro, const int16_t* accel,
                     const int16_t* mag, const uint8_t* mag_valid, const uint32_t* dt_us,
                     int32_t* q_out, int32_t* ypr_out, uint8_t* flags_out, int32_t* bias_out) {
  fx::AhrsFx* s = static_cast<fx::AhrsFx*>(state);
  for (size_t i = 0; i < n; ++i) {
    fx::ImuRaw raw;
    for (int j = 0; j < 3; ++j) {
      raw.gyro[j] = gyro[3 * i + j];
      raw.accel[j] = accel[3 * i + j];
      raw.mag[j] = mag[3 * i + j];
    }
    raw.mag_valid = mag_valid[i] != 0;
    uint8_t f = fx::ahrs_fx_update(s, raw, dt_us[i]);
    if (flags_out) flags_out[i] = f;
    if (q_out) fx::ahrs_fx_quaternion(s, q_out + 4 * i);
    if (ypr_out) fx::ahrs_fx_angles(s, ypr_out + 3 * i);
    if (bias_out) fx::ahrs_fx_gyro_bias(s, bias_out + 3 * i);
  }
}

void fxt_get_quaternion(const void* state, int32_t q_out[4]) {
  fx::ahrs_fx_quaternion(static_cast<const fx::AhrsFx*>(state), q_out);
}

void fxt_angles_many(size_t n, const int32_t* q_q30, int32_t declination_deg_q16,
                     int32_t* ypr_out) {
  for (size_t i = 0; i < n; ++i) fx::ahrs_fx_angles_of(q_q30 + 4 * i, declination_deg_q16, ypr_out + 3 * i);
}

void fxt_rsqrt_many(size_t n, const uint32_t* x, uint16_t* y, uint8_t* k) {
  for (size_t i = 0; i < n; ++i) y[i] = fx::rsqrt_q15(x[i], k + i);
}

void fxt_sqrt_many(size_t n, const uint32_t* x, uint16_t* y) {
  for (size_t i = 0; i < n; ++i) y[i] = fx::sqrt_q30_to_q15(x[i]);
}

void fxt_atan2_many(size_t n, const int32_t* y, const int32_t* x, int32_t* out) {
  for (size_t i = 0; i < n; ++i) out[i] = fx::atan2_deg_q16(y[i], x[i]);
}

void fxt_asin_many(size_t n, const int16_t* s_q15, int32_t* out) {
  for (size_t i = 0; i < n; ++i) out[i] = fx::asin_deg_q16(s_q15[i]);
}

void fxt_ak8963_to_chip_many(size_t n, const int16_t* in, int16_t* out) {
  for (size_t i = 0; i < n; ++i) {
    fx::Vec3i16 v = {in[3 * i], in[3 * i + 1], in[3 * i + 2]};
    fx::Vec3i16 r = fx::ak8963_to_chip(v);
    out[3 * i] = r.x;
    out[3 * i + 1] = r.y;
    out[3 * i + 2] = r.z;
  }
}

void fxt_chip_to_body_many(size_t n, const int16_t* in, int16_t* out) {
  for (size_t i = 0; i < n; ++i) {
    fx::Vec3i16 v = {in[3 * i], in[3 * i + 1], in[3 * i + 2]};
    fx::Vec3i16 r = fx::chip_to_body(v);
    out[3 * i] = r.x;
    out[3 * i + 1] = r.y;
    out[3 * i + 2] = r.z;
  }
}

void fxt_asa_adjust_many(size_t n, const int16_t* h, const uint8_t* asa, int16_t* out) {
  for (size_t i = 0; i < n; ++i) out[i] = fx::ak8963_adjust(h[i], asa[i]);
}

namespace {
// A calibration record's first 73 bytes (twin.CAL_RECORD, below)
void read_calibration(const uint8_t* r, fx::Calibration* c, fx::CalibrationCounts* k) {
  memcpy(c->accel.m, r, 18);
  memcpy(c->mag.m, r + 18, 18);
  memcpy(k->gyro_bias, r + 36, 6);
  memcpy(k->accel_offset, r + 42, 6);
  memcpy(k->mag_offset, r + 48, 6);
  memcpy(k->gsens_q16, r + 54, 18);
  k->has_gsens = r[72] != 0;
}
}  // namespace

// calibration_apply on packed records (twin.CAL_RECORD, as bench_uart's 'M' 10 reads them):
// accel matrix [9], mag matrix [9], gyro_bias [3], accel_offset [3], mag_offset [3],
// gsens_q16 [9] (int16), has_gsens (u8), accel [3], gyro [3], mag [3] (int16); out: the
// calibrated accel, gyro, mag.
void fxt_calibrate_many(size_t n, const uint8_t* records, int16_t* out) {
  for (size_t i = 0; i < n; ++i, records += 91, out += 9) {
    fx::Calibration c;
    fx::CalibrationCounts k;
    int16_t v[9];
    read_calibration(records, &c, &k);
    memcpy(v, records + 73, 18);
    fx::calibration_apply(c, k, v, v + 3, v + 6);
    memcpy(out, v, 18);
  }
}

// calibration_apply_body on the same records, their accel and gyro sent big-endian (as
// bench_uart's 'M' 11 does); out: accel, gyro in body axes.
void fxt_calibrate_body_many(size_t n, const uint8_t* records, int16_t* out) {
  for (size_t i = 0; i < n; ++i, records += 91, out += 6) {
    fx::Calibration c;
    fx::CalibrationCounts k;
    read_calibration(records, &c, &k);
    uint8_t be[12];
    for (int j = 0; j < 12; j += 2) {  // the record's little-endian int16, byte-swapped
      be[j] = records[73 + j + 1];
      be[j + 1] = records[73 + j];
    }
    fx::calibration_apply_body(c, k, be, be + 6, out, out + 3);
  }
}

}  // extern "C"
