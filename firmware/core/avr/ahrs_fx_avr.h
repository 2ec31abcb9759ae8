// The AVR assembly kernels of the filter (ahrs_fx_avr.S): their C interface and the
// structure offsets they use. Included by the assembly and by core/ahrs_fx.cpp, which
// checks every offset with static_assert (AVR only: the host twin runs the C++).
#pragma once

// fx::AhrsFx (ahrs_fx.h), packed as avr-gcc lays it out (no padding on AVR)
#define S_Q 0            // int32_t q_q30[4]
#define S_BIAS 16        // int32_t gyro_bias_q16[3]
#define S_GRESID 28      // uint16_t gyro_resid_q16_ob[3]
#define S_PRESID 34      // uint16_t p_resid_q16_ob[4]
#define S_FLAGS 42       // uint8_t flags
#define S_ZETA_ON 43     // bool zeta_on
#define S_DT_SLOT 44     // uint8_t dt_slot
#define S_ACCEL_LO 45    // uint32_t accel_lo
#define S_ACCEL_HI 49    // uint32_t accel_hi
#define S_Q15 53         // int16_t q_q15[4] (ldd from s reaches it: below 64)
#define S_GYRO_US 61     // uint32_t gyro_us_q16
#define S_BETA_US 65     // uint32_t beta_us_q16
#define S_ZETA_US 69     // uint32_t zeta_us_q16
#define S_DTC 77         // AhrsFxDt dtc[DT_SLOTS]
#define DTC_SIZE 27
#define DT_SLOTS 4       // kAhrsDtSlots (ahrs_fx.h): the slot is dt & (DT_SLOTS - 1)
#define S_MAG_IN 185     // int16_t mag_in[3]
#define S_MAG_UNIT 191   // int16_t mag_unit_q15[3]
#define S_BIAS_SUM 197   // int16_t bias_sum_q12[3]
#define S_BIAS_COUNT 203 // uint8_t bias_count
#define S_NORM_COUNT 204 // uint8_t norm_count
#define NORM_EVERY 8     // kNormEvery (ahrs_fx.cpp)
#define BIAS_BATCH 8     // kBiasBatch (ahrs_fx.cpp)
// dt below which the field's unit vector is kept (kFieldMemoDtUs, ahrs_fx.cpp): a
// multiple of 256, so that the high byte alone decides
#define FIELD_MEMO_DT_US 0x2300
// fx::AhrsFxDt
#define D_DT_US 0        // uint16_t dt_us
#define D_KDT 2          // uint16_t kdt
#define D_BDT 4          // uint32_t bdt
#define D_ZDT 8          // uint32_t zdt
#define D_OUT_ROUND 12   // int32_t out_round
#define D_OUT_SHIFT 16   // int8_t out_shift
#define D_P_MAX 17       // int16_t p_max
#define D_KDT_FRAC 19    // uint8_t kdt_frac
#define D_KDT_ACC 20     // uint8_t kdt_acc
#define D_NORM_MB 21     // uint16_t norm_mb
#define D_NORM_BM 23     // uint16_t norm_bm
#define D_NORM_MK 25     // uint8_t norm_mk
#define D_NORM_TOP 26    // uint8_t norm_top

// fx::ImuRaw
#define RAW_GYRO 0      // int16_t gyro[3]
#define RAW_ACCEL 6     // int16_t accel[3]
#define RAW_MAG 12      // int16_t mag[3]
#define RAW_MAG_VALID 18  // bool mag_valid

// AhrsFxFlag (ahrs_fx.h)
#define F_INIT 0x01
#define F_MAG_UNUSED 0x02
#define F_ACCEL_REJ 0x04
#define F_UNALIGNED 0x08
#define F_GYRO_SAT 0x10
#define F_ACCEL_SAT 0x20
#define F_DT_CLAMPED 0x40

// fx_avr_fuse's mode bits (fx_fuse_cold's mode)
#define FUSE_ACCEL_BIT 0
#define FUSE_MAG_BIT 1
#define FUSE_ZETA_BIT 2
#define FUSE_ACCEL (1 << FUSE_ACCEL_BIT)
#define FUSE_MAG (1 << FUSE_MAG_BIT)
#define FUSE_ZETA (1 << FUSE_ZETA_BIT)

// Work (ahrs_fx.cpp)
#define K_Q 0    // int16_t q[4]
#define K_P 8    // int16_t p[4]
#define K_U 16   // int16_t u[4]
#define K_R 24   // int16_t r[9]
#define K_A 42   // int16_t a[3]
#define K_M 48   // int16_t m[3]
#define K_E 54   // int16_t e[3]
#define K_V 60   // int32_t v[3]
#define K_S 72   // int32_t s
#define K_SIZE 76  // sizeof(Work): fx_avr_fuse keeps one in its frame

// rotation_rows' rows (ahrs_fx.cpp): bit 0 leaves out row 1, bit 1 rows 0 and 1
#define ROWS_ALL 0
#define ROWS_FIELD 1
#define ROWS_GRAVITY 2

#ifndef __ASSEMBLER__
#include <stdint.h>
extern "C" {
// rotation_rows(k, rows), rows ROWS_ALL, ROWS_FIELD or ROWS_GRAVITY
void fx_avr_rotation(void* k, uint8_t rows);
// unit_from_normalized(g, n, out) and unit3(in, negate, out) (0 for a zero vector)
void fx_avr_unit_n(const int16_t* g, uint8_t n, int16_t* out);
uint8_t fx_avr_unit3(const int16_t in[3], uint8_t negate, int16_t out[3]);
// ahrs_fx_update past its dt clamp, in one call (flags: kAhrsDtClamped or 0), with the
// working set (Work) in its own frame: the dt constants (fx_select_dt when dt is not the
// current slot's, unless initialising); the sample's flags, then initialise() when it must
// run (fx_fuse_cold, nothing else done), else the stages: the Q15 q; with the
// accelerometer accepted unit3(accel), rotation_rows, with a field unit3(mag), the
// gradient terms (cross_into, s, field_terms) and u (normalize_n,
// unit_from_normalized); the bias update with zeta on, increment and integrate, and
// normalize_q (fx_fuse_slow) when the step was too large for the series. Sets s->flags and
// returns them.
uint8_t fx_avr_fuse(void* s, const void* raw, uint8_t flags, uint16_t dt);
// refresh_q15 (ahrs_fx.cpp): out[i] = q30_to_q15(q[i])
void fx_avr_q15_of4(const int32_t q[4], int16_t out[4]);
// normalize_q's first pass (ahrs_fx.cpp) on q: 0 when done, else 1 with q unchanged
uint8_t fx_avr_renorm(int32_t* q);
// select_dt(s, dt), initialise() and normalize_q(s->q_q30) (ahrs_fx.cpp), for fx_avr_fuse
void fx_select_dt(void* s, uint16_t dt);
uint8_t fx_fuse_cold(void* s, const void* raw, uint8_t flags, uint8_t mode);
void fx_fuse_slow(void* s);
// dt_changed(s, d, dt): the constants of dt into d
void fx_avr_dt_changed(const void* s, void* d, uint16_t dt);
}
#endif
