// The fixed-point Madgwick MARG filter of fixahrs: S. O. H. Madgwick, "An efficient
// orientation filter for inertial and inertial/magnetic sensor arrays" (2010), with
// magnetic distortion compensation ((45), (46)) and gyro bias drift compensation
// ((47)-(49)), in NED / body frames (docs/frames.md). host/fixahrs/reference.py is the
// float64 reference it is checked against; docs/filter.md has the derivation.
//
// Use (Fusion style):
//   fx::AhrsFxSettings cfg;  fx::ahrs_fx_default_settings(&cfg);  cfg.gyro_fs = 1; ...
//   fx::AhrsFx ahrs;         fx::ahrs_fx_init(&ahrs, &cfg);
//   per sample:  fx::ahrs_fx_update(&ahrs, raw, dt_us);   (raw in BODY axes, axes.h)
//   when needed: fx::ahrs_fx_quaternion(&ahrs, q_q30);  fx::ahrs_fx_angles(&ahrs, ypr);
// The caller owns the state; there is no global state, no heap and no float on the
// per-sample path. The settings struct uses integers so that no soft-float code is linked.
//
// Q formats of the state and interface (ranges):
//   q_q30          int32 Q2.30, |q| = 1: each component in [-1, 1]; w, x, y, z, body -> NED
//   ypr_deg_q16    int32 deg Q16.16: yaw and roll in [-180, 180), pitch in [-90, 90]
//   gyro_bias_q16  int32, gyro counts Q16.16 (body axes), |bias| <= 16384 counts
//   beta_q16       uint16 rad/s Q0.16 (0 .. 1)
//   zeta_q24       uint16 rad/s^2 Q0.24 (0 .. 0.0039)
//   declination_deg_q16  int32 deg Q16.16
// Internal formats (ahrs_fx.cpp): Q1.15 unit vectors and rotation-matrix rows, Q2.30
// products, Q29 gradient terms, the body increment p in Q2.30 rad.
#pragma once
#include <stdint.h>

namespace fx {

// One sample in BODY axes (docs/frames.md), as register counts: gyro and accelerometer at
// the full-scale ranges of the settings, the field after the ASA adjustment (any scale:
// the filter normalises it). mag_valid is false while the field is stale, overflowed
// (HOFL) or absent: the filter then runs 6-DOF.
struct ImuRaw {
  int16_t gyro[3];
  int16_t accel[3];
  int16_t mag[3];
  bool mag_valid;
};

// Flags (the ATTITUDE message's flags byte, docs/protocol.md); soft states, not errors.
enum AhrsFxFlag : uint8_t {
  kAhrsInitialising = 1u << 0,      // no sample with a usable accelerometer yet
  kAhrsMagUnused = 1u << 1,         // this update ran 6-DOF (field invalid or zero)
  kAhrsAccelRejected = 1u << 2,     // |f| outside 1 g +- accel_rejection: gyro only
  kAhrsHeadingUnaligned = 1u << 3,  // started without a field: heading is arbitrary
  kAhrsGyroSaturated = 1u << 4,     // a gyro channel sat at its rail this update
  kAhrsAccelSaturated = 1u << 5,    // an accelerometer channel sat at its rail (rejected)
  kAhrsDtClamped = 1u << 6,         // dt over 65.535 ms, or a step over 0.5 rad, clamped
};

struct AhrsFxSettings {
  // MPU-9250 FS_SEL (0..3 = +-250/500/1000/2000 dps) and AFS_SEL (0..3 = 2/4/8/16 g).
  // Default 1 and 1 (+-500 dps, +-4 g), the application's configuration.
  uint8_t gyro_fs;
  uint8_t accel_fs;
  // Madgwick (50): beta = sqrt(3/4) * gyro error. Default 1486 = 0.02267 rad/s, for a
  // 1.5 deg/s mean-zero error of a calibrated MPU-9250 (docs/filter.md).
  uint16_t beta_q16;
  // Madgwick (51): zeta = sqrt(3/4) * gyro drift rate. Default 2535 = 1.511e-4 rad/s^2,
  // for 0.01 deg/s/s of warm-up drift. 0 switches the bias estimate off.
  uint16_t zeta_q24;
  // Accelerometer rejection: skip the correction when | |f| - 1 g | exceeds this (milli-g).
  // Default 200. 0 keeps every non-zero sample.
  uint16_t accel_rejection_mg;
  // Magnetic declination (east positive), added to the yaw. Default 0.
  int32_t declination_deg_q16;
};

// Slots of per-interval constants in the state (AhrsFx::dtc), indexed by dt's low bits
constexpr uint8_t kAhrsDtSlots = 4;

// The constants of one sample interval, from dt alone (ahrs_fx.cpp, dt_changed), and the
// one state that goes with them (kdt_acc).
struct AhrsFxDt {
  uint16_t dt_us;
  uint16_t kdt;       // gyro count -> p units, Q16 (truncated: kdt + kdt_frac / 256 is exact
                      // to 2^-23)
  uint32_t bdt;       // beta dt 2^(S + 17)
  uint32_t zdt;       // bias gain of a batch's sum (kBiasBatch samples of u_v / kBiasBatch)
  int32_t out_round;  // rounding constant of the shift below
  int8_t out_shift;   // S - 15
  int16_t p_max;      // 0.5 rad in p units (or the int16 limit)
  uint8_t kdt_frac;   // kdt's next 8 bits, /256
  uint8_t kdt_acc;    // their sigma-delta: a sample uses kdt + the carry of kdt_acc + kdt_frac
  // The normalised increment (ahrs_fx.cpp, normalised_increment), for k = out_shift in
  // [4, 7]: 2^(17 - 2k), b2 2^(9 - k) (bdt = b2 2^16), 2^(k - 1), and the bound of
  // hi16(|p_v|^2)'s high byte (0: this dt always measures |q|)
  uint16_t norm_mb;
  uint16_t norm_bm;
  uint8_t norm_mk;
  uint8_t norm_top;
};

// The whole filter state; the caller owns it (205 bytes on AVR).
struct AhrsFx {
  int32_t q_q30[4];
  int32_t gyro_bias_q16[3];
  // The sigma-delta residues, in [-2^15, 2^15), stored in offset binary (residue + 2^15,
  // so 0x8000 is a residue of 0): of the rate rounding (Q16 counts) and of the body
  // increment (Q16 of 2^-S rad). In that form the AVR's borrows and high words are the
  // roundings' carries (ahrs_fx.cpp, increment).
  uint16_t gyro_resid_q16_ob[3];
  uint16_t p_resid_q16_ob[4];
  uint8_t flags;
  // Derived from the settings by ahrs_fx_init (these three read on every update):
  bool zeta_on;
  uint8_t dt_slot;  // dtc[dt_slot] is this sample's (below)
  uint32_t accel_lo;      // bounds of |f|^2 in counts^2
  uint32_t accel_hi;
  // q_q30 rounded to Q1.15 (q30_to_q15), for the next update's R(q) and q (x) p: made
  // wherever q_q30 changes (refresh_q15), on the AVR by |q| = 1's correction itself.
  int16_t q_q15[4];
  // Derived from the settings by ahrs_fx_init:
  uint32_t gyro_us_q16;   // half angle per count per us: Q2.30 rad * 2^16 ... see .cpp
  uint32_t beta_us_q16;   // beta * 2^31 per us, Q16
  uint32_t zeta_us_q16;   // bias gain per us, Q16
  int32_t declination_deg_q16;
  // The constants of the sample intervals seen, one slot per value of dt's two low bits
  // (select_dt). A board's intervals alternate between two values (the MPU-9250's clock
  // against the microsecond clock), and where the CPU is busy when the data-ready edge
  // comes, the interrupt's stamp can fall a microsecond late: one interval grows by one,
  // the next shrinks by one. Those four neighbours map to four different slots.
  AhrsFxDt dtc[kAhrsDtSlots];
  // The last field's counts and their unit vector (Q15), kept while samples come faster
  // than the AK8963 renews the field (dt under 8,960 us): the same counts then give the
  // same vector without the work (a memo; the integers do not change).
  int16_t mag_in[3];
  int16_t mag_unit_q15[3];
  // The bias step (48) in batches of 8 samples: u_v / 8, rounded, summed here, and the
  // bias moved by the sum on every 8th sample (ahrs_fx.cpp, bias_step).
  int16_t bias_sum_q12[3];
  uint8_t bias_count;
  // Samples since |q| was last measured (normalised_increment)
  uint8_t norm_count;
};

void ahrs_fx_default_settings(AhrsFxSettings* settings);
void ahrs_fx_init(AhrsFx* s, const AhrsFxSettings* settings);

// One update over dt_us microseconds since the previous sample; returns the flags.
// The first sample with a usable accelerometer sets the orientation (tilt from gravity,
// heading from the field when it is valid) and does not integrate.
uint8_t ahrs_fx_update(AhrsFx* s, const ImuRaw& raw, uint32_t dt_us);

inline uint8_t ahrs_fx_flags(const AhrsFx* s) { return s->flags; }
void ahrs_fx_quaternion(const AhrsFx* s, int32_t q_q30[4]);
void ahrs_fx_gyro_bias(const AhrsFx* s, int32_t gyro_bias_q16[3]);

// ZYX yaw, pitch, roll (deg Q16.16) of a unit quaternion, well conditioned at +-90 deg
// pitch, declination added to the yaw: the wire format of the ATTITUDE message.
void ahrs_fx_angles_of(const int32_t q_q30[4], int32_t declination_deg_q16,
                       int32_t ypr_deg_q16[3]);
inline void ahrs_fx_angles(const AhrsFx* s, int32_t ypr_deg_q16[3]) {
  ahrs_fx_angles_of(s->q_q30, s->declination_deg_q16, ypr_deg_q16);
}

}  // namespace fx
