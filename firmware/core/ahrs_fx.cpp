// The fixed-point Madgwick filter (ahrs_fx.h). Equation numbers are those of Madgwick's
// 2010 report, as in host/fixahrs/reference.py; docs/filter.md derives the compact form.
//
// One update, with q the unit quaternion (body -> NED) and R(q) its matrix:
//   e_g = R^T d (d = (0,0,1), NED down), a = -f/|f|            gravity: (25)
//   h_z = (R m)_z, b = (b_x, 0, h_z), e_b = R^T b               field: (45), (46), (29)
//     b_x = sqrt(|m|^2 - h_z^2), the report's sqrt(h_x^2 + h_y^2) for an orthonormal R
//   J^T f = 2 q (x) (s, v)                                     the gradient (34), with
//     v = e_g x a + e_b x m,  s = (e_g - d).(e_g - a) + (e_b - b).(e_b - m), in its first
//     order (a_z - e_g,z) + b.(m - e_b)
//   u = (s, v) / |(s, v)|: q_dot_eps = q (x) u                 (44)
//   omega_eps = 2 v/|(s, v)| = 2 u_v; bias += zeta omega_eps dt (47), (48)
//   omega_c = omega - bias                                     (49)
//   q <- q + q (x) p, p = (0, omega_c dt / 2) - beta dt u      (12), (42), (43) in one product
//   q <- q / |q|
// Formats: unit vectors and R entries Q1.15; products Q2.30; v and s Q29; u Q1.15; the body
// increment p int16 in units of 2^-S rad (S per dt: one gyro count is 0.5..1 unit); q Q2.30.
// The gyro rate is rounded to whole counts and p to its units, each with its residue carried
// to the next sample (sigma-delta), so the integrated angle never strays from the exact one
// by more than half a unit.
// This C++ is the definition of every integer the filter computes, and what the host twin
// runs. On AVR the per-sample stages (the sample's flags, R(q), the unit vectors, the
// gradient terms, the direction u, the bias and increment, the integration and |q| = 1 with
// the Q15 copy of q that the next update uses) run as assembly, core/avr/ahrs_fx_avr.S, which computes the same integers
// (tests/test_twin.py: bit for bit on 10,000 samples with extreme inputs, and on edge
// cases); the C++ beside each call is what it replaces. The cold paths (initial
// orientation, dt changes, the full renormalisation) stay C++ on both, but for the
// renormalisation's series pass, which on AVR is the assembly's (fx_avr_renorm).
#include "core/ahrs_fx.h"

#include "core/fx_math.h"
#if defined(__AVR__)
#include "core/avr/ahrs_fx_avr.h"
#endif

namespace fx {

namespace {

// Per full-scale range (MPU-9250 product specification 3.1: 131, 65.5, 32.8, 16.4 LSB/dps),
// rpc = (pi/180) / LSB rad per count:
//   kGyroUs = rpc * 2^61 * 1e-6     so that (kGyroUs * dt_us) >> 16 = rpc dt 2^45
//   kZetaC  = 1.024e-3 / rpc * 2^16 so that (kZetaC * zeta_q24) >> 16 = 4 zeta 1e-6 / rpc 2^32
// (values: python3 firmware/core/fx_coeffs.py --constants; docs/filter.md).
uint32_t gyro_us_q16_for(uint8_t fs) {
  switch (fs & 3u) {
    case 0: return 307210325ul;
    case 1: return 614420650ul;
    case 2: return 1226968065ul;
    default: return 2453936131ul;
  }
}

uint32_t zeta_c_for(uint8_t fs) {
  switch (fs & 3u) {
    case 0: return 503702ul;
    case 1: return 251851ul;
    case 2: return 126118ul;
    default: return 63059ul;
  }
}

const uint32_t kBetaC = 140737488ul;  // 2^31 * 1e-6 * 2^16: beta_us = beta_q16 * 2^31 * 1e-6

FX_INLINE int32_t twice(int32_t x) { return x * 2; }  // (a shift; << of a negative is UB)
FX_INLINE int32_t half(int32_t x) { return x >> 1; }
FX_INLINE uint32_t abs32(int32_t v) {
  return v < 0 ? 0u - static_cast<uint32_t>(v) : static_cast<uint32_t>(v);
}

// A Q15 unit vector from an int16 vector of n components whose largest magnitude is in
// [2^14, 2^15) (so the sum of squares is in [2^28, 2^32) and rsqrt's k is 0 or 1).
void unit_from_normalized(const int16_t* g, uint8_t n, int16_t* out) {
#if defined(__AVR__)
  fx_avr_unit_n(g, n, out);
#else
  uint32_t sum = 0;
  for (uint8_t i = 0; i < n; ++i) sum += static_cast<uint32_t>(mul_ss(g[i], g[i]));
  uint8_t k;
  const uint16_t y = rsqrt_q15(sum, &k);
  for (uint8_t i = 0; i < n; ++i) {
    const int32_t p = mul_su(g[i], y);
    out[i] = k ? sat16(shr15(p + 0x4000)) : sat16(hi16(p + 0x8000));
  }
#endif
}

// Q15 unit vector of int16 counts (negated first when asked; -32768 reads as -32767);
// false when the vector is zero.
bool unit3(const int16_t in[3], bool negate, int16_t out[3]) {
#if defined(__AVR__)
  return fx_avr_unit3(in, negate, out) != 0;
#else
  int32_t v[3];
  for (uint8_t i = 0; i < 3; ++i) {
    const int32_t c = in[i] == -32768 ? -32767 : in[i];
    v[i] = negate ? -c : c;
  }
  int16_t g[3];
  if (normalize_n(v, 3, g) == kNoExponent) return false;
  unit_from_normalized(g, 3, out);
  return true;
#endif
}

// q / |q| for |q| near 1: |q|^2 from the high (Q14) words and the low words' high bytes,
// then one step of
// 1/sqrt(1 + e) = 1 - e/2 + 3e^2/8, applied as q += h c. Larger |e| (steps of more than
// ~0.06 rad) first scale by the reciprocal square root of |q|^2.
void normalize_q(int32_t q[4]) {
  for (uint8_t pass = 0; pass < 2; ++pass) {
#if defined(__AVR__)
    if (fx_avr_renorm(q) == 0) return;  // the series below, in assembly
#endif
    int16_t h[4];
    for (uint8_t i = 0; i < 4; ++i) h[i] = hi16(q[i] + 0x8000);
    const int32_t n28 = dot4(h, h);
#if !defined(__AVR__)
    int16_t l8[4];  // the low words' high bytes (floor(l / 2^8): at most 2^-21 of e)
    for (uint8_t i = 0; i < 4; ++i) {
      const int32_t l = q[i] - static_cast<int32_t>(h[i]) * 65536L;
      l8[i] = static_cast<int16_t>(l >> 8);
    }
    const int32_t e = n28 + (dot4(h, l8) >> 7) - (1L << 28);  // |q|^2 - 1, Q28
    if (e >= -(1L << 20) && e <= (1L << 20)) {              // |e| <= 2^-8
      const int32_t e31 = e * 8;                             // e in Q31
      const int16_t e16 = hi16(e31 * 2 + 0x8000);            // e in Q16
      const int32_t t = (((mul_ss(e16, e16) + 0x80) >> 8) * 3) >> 3;  // 3e^2/8, Q24
      const int16_t c = sat16(t - ((e31 + 0x80) >> 8));                 // - e/2, Q24
      for (uint8_t i = 0; i < 4; ++i) q[i] += (mul_ss(h[i], c) + 0x80) >> 8;  // Q14 Q24
      return;
    }
#endif
    uint8_t k;
    const uint16_t y = rsqrt_q15(static_cast<uint32_t>(n28), &k);  // 1/|q| = y 2^(k - 17)
    for (uint8_t i = 0; i < 4; ++i) {
      int32_t v = mulhi_s32_u16(q[i], y);
      for (uint8_t j = 1; j < k; ++j) v *= 2;
      q[i] = v;
    }
  }
}

#if !defined(__AVR__)  // (on AVR: RAIL in fx_avr_fuse)
bool saturated(const int16_t v[3]) {
  for (uint8_t i = 0; i < 3; ++i) {
    if (v[i] == 32767 || v[i] == -32768) return true;
  }
  return false;
}
#endif

// Sample intervals below this (8,960 us: above ~112 Hz) may see the AK8963's field, which
// it renews at 100 Hz, again: the state keeps the last field's unit vector for its counts.
const uint16_t kFieldMemoDtUs = 0x2300;

#if !defined(__AVR__)  // (on AVR: in fx_avr_fuse)
// (28) m = the field's unit vector, from the memo when dt is short and the counts are the
// last field's
void field_unit(AhrsFx* s, const int16_t mag[3], uint16_t dt, int16_t m[3]) {
  const bool memo = dt < kFieldMemoDtUs;
  if (memo && mag[0] == s->mag_in[0] && mag[1] == s->mag_in[1] && mag[2] == s->mag_in[2]) {
    for (uint8_t i = 0; i < 3; ++i) m[i] = s->mag_unit_q15[i];
    return;
  }
  unit3(mag, false, m);
  if (!memo) return;
  for (uint8_t i = 0; i < 3; ++i) {
    s->mag_in[i] = mag[i];
    s->mag_unit_q15[i] = m[i];
  }
}
#endif

// The working set of one update, shared by the stages below (each a small function, so
// that avr-gcc keeps its few live values in registers instead of spilling a big frame).
struct Work {
  int16_t q[4];  // w, x, y, z, Q15
  int16_t p[4];  // body increment, 2^-S rad
  int16_t u[4];  // (s, v) / |(s, v)|, Q15: q_dot_eps = q (x) u, (44)
  int16_t r[9];  // R(q) row-major, Q15; row 2 is e_g = R^T d
  int16_t a[3];  // measured gravity direction -f/|f|, Q15
  int16_t m[3];  // measured field direction, Q15
  int16_t e[3];  // e_b = R^T b, Q15
  int32_t v[3];  // e_g x a + e_b x m, Q29
  int32_t s;     // (a_z - e_g,z) + b.(m - e_b): the radial terms' first order, Q29
};

#if defined(__AVR__)
// The assembly kernels' view of the two structures (core/avr/ahrs_fx_avr.h).
#define FX_AT(T, f, off) static_assert(__builtin_offsetof(T, f) == (off), #f)
FX_AT(AhrsFx, q_q30, S_Q);
FX_AT(AhrsFx, gyro_bias_q16, S_BIAS);
FX_AT(AhrsFx, gyro_resid_q16_ob, S_GRESID);
FX_AT(AhrsFx, p_resid_q16_ob, S_PRESID);
FX_AT(AhrsFx, dt_slot, S_DT_SLOT);
FX_AT(AhrsFx, dtc, S_DTC);
FX_AT(AhrsFx, mag_in, S_MAG_IN);
FX_AT(AhrsFx, mag_unit_q15, S_MAG_UNIT);
FX_AT(AhrsFxDt, dt_us, D_DT_US);
FX_AT(AhrsFxDt, kdt, D_KDT);
FX_AT(AhrsFxDt, bdt, D_BDT);
FX_AT(AhrsFxDt, zdt, D_ZDT);
FX_AT(AhrsFxDt, out_round, D_OUT_ROUND);
FX_AT(AhrsFxDt, out_shift, D_OUT_SHIFT);
FX_AT(AhrsFxDt, p_max, D_P_MAX);
FX_AT(AhrsFxDt, kdt_frac, D_KDT_FRAC);
FX_AT(AhrsFxDt, kdt_acc, D_KDT_ACC);
FX_AT(AhrsFxDt, norm_mb, D_NORM_MB);
FX_AT(AhrsFxDt, norm_bm, D_NORM_BM);
FX_AT(AhrsFxDt, norm_mk, D_NORM_MK);
FX_AT(AhrsFxDt, norm_top, D_NORM_TOP);
static_assert(sizeof(AhrsFxDt) == DTC_SIZE, "AhrsFxDt size (core/avr/ahrs_fx_avr.h)");
static_assert(kAhrsDtSlots == DT_SLOTS, "DT_SLOTS (core/avr/ahrs_fx_avr.h)");
FX_AT(Work, q, K_Q);
FX_AT(Work, r, K_R);
FX_AT(Work, a, K_A);
FX_AT(Work, m, K_M);
FX_AT(Work, e, K_E);
FX_AT(Work, v, K_V);
FX_AT(Work, s, K_S);
FX_AT(Work, u, K_U);
FX_AT(Work, p, K_P);
static_assert(sizeof(Work) == K_SIZE, "Work size (core/avr/ahrs_fx_avr.h)");
FX_AT(ImuRaw, gyro, RAW_GYRO);
FX_AT(ImuRaw, accel, RAW_ACCEL);
FX_AT(ImuRaw, mag, RAW_MAG);
FX_AT(ImuRaw, mag_valid, RAW_MAG_VALID);
FX_AT(AhrsFx, flags, S_FLAGS);
FX_AT(AhrsFx, accel_lo, S_ACCEL_LO);
FX_AT(AhrsFx, accel_hi, S_ACCEL_HI);
FX_AT(AhrsFx, zeta_on, S_ZETA_ON);
FX_AT(AhrsFx, gyro_us_q16, S_GYRO_US);
FX_AT(AhrsFx, beta_us_q16, S_BETA_US);
FX_AT(AhrsFx, zeta_us_q16, S_ZETA_US);
FX_AT(AhrsFx, q_q15, S_Q15);
static_assert(F_INIT == kAhrsInitialising && F_MAG_UNUSED == kAhrsMagUnused &&
                  F_ACCEL_REJ == kAhrsAccelRejected && F_UNALIGNED == kAhrsHeadingUnaligned &&
                  F_GYRO_SAT == kAhrsGyroSaturated && F_ACCEL_SAT == kAhrsAccelSaturated &&
                  F_DT_CLAMPED == kAhrsDtClamped,
              "the flags of core/avr/ahrs_fx_avr.h");
FX_AT(AhrsFx, bias_sum_q12, S_BIAS_SUM);
FX_AT(AhrsFx, bias_count, S_BIAS_COUNT);
FX_AT(AhrsFx, norm_count, S_NORM_COUNT);
#undef FX_AT
static_assert(sizeof(AhrsFx) == 205, "AhrsFx size (ahrs_fx.h)");
static_assert(kFieldMemoDtUs == FIELD_MEMO_DT_US, "core/avr/ahrs_fx_avr.h");
#endif

// R(q) from the Q15 quaternion, the rows that `rows` names (kRowsAll; kRowsField, rows 0
// and 2: e_b and h_z; kRowsGravity, row 2: e_g). Products qa qb, then each entry
// 2 (P1 -+ P2) or 1 - 2 (P1 + P2): kRot gives the product pairs as index nibbles
// (w x y z = 0 1 2 3), the two products of each entry, and the kind (bit 7: diagonal,
// bit 6: minus).
const uint8_t kRowsAll = 0, kRowsField = 1, kRowsGravity = 2;
#if defined(__AVR__)
static_assert(kRowsAll == ROWS_ALL && kRowsField == ROWS_FIELD && kRowsGravity == ROWS_GRAVITY,
              "rotation_rows' rows (core/avr/ahrs_fx_avr.h)");
#else
const uint8_t kProd[9] = {0x11, 0x22, 0x33, 0x12, 0x13, 0x23, 0x01, 0x02, 0x03};
//                       xx    yy    zz    xy    xz    yz    wx    wy    wz
const uint8_t kRot[9][2] = {{0x81, 2}, {0x43, 8}, {0x04, 7},   // 1-2(yy+zz) 2(xy-wz) 2(xz+wy)
                            {0x03, 8}, {0x80, 2}, {0x45, 6},   // 2(xy+wz) 1-2(xx+zz) 2(yz-wx)
                            {0x44, 7}, {0x05, 6}, {0x80, 1}};  // 2(xz-wy) 2(yz+wx) 1-2(xx+yy)
#endif
__attribute__((noinline)) void rotation_rows(Work* k, uint8_t rows) {
#if defined(__AVR__)
  fx_avr_rotation(k, rows);
#else
  int32_t pr[9];
  for (uint8_t i = 0; i < 9; ++i) pr[i] = mul_ss(k->q[kProd[i] >> 4], k->q[kProd[i] & 15]);
  for (uint8_t i = 0; i < 9; ++i) {
    if ((rows == kRowsGravity && i < 6) || (rows == kRowsField && i >= 3 && i < 6)) continue;
    const uint8_t kind = kRot[i][0];
    const int32_t a = pr[kind & 15], b = pr[kRot[i][1]];
    int32_t v;
    if (kind & 0x80) {
      v = (1L << 30) - (a + b) - (a + b);
    } else {
      v = twice(kind & 0x40 ? a - b : a + b);
    }
    k->r[i] = q30_to_q15(v);
  }
#endif
}

#if !defined(__AVR__)
// v = c x m for Q15 vectors (Q30), halved into Q29 and added to v when `add`.
__attribute__((noinline)) void cross_into(int32_t* v, const int16_t* c, const int16_t* m, bool add) {
  for (uint8_t i = 0; i < 3; ++i) {
    const uint8_t j = i == 2 ? 0 : static_cast<uint8_t>(i + 1), l = j == 2 ? 0 : static_cast<uint8_t>(j + 1);
    const int32_t x = half(msc2(c[j], m[l], c[l], m[j]));
    v[i] = add ? v[i] + x : x;
  }
}

// The field terms: (45), (46), (29), adding e_b x m to v and the radial term
// (e_b - b).(e_b - m) to s, in its first order b.(m - e_b) (Q30 >> 1: Q29; see s in
// ahrs_fx_update; the differences saturate to int16, which only an absurd state reaches).
// b_x = sqrt(|m|^2 - h_z^2), which equals the report's sqrt(h_x^2 + h_y^2) for an
// orthonormal R and needs neither h_x, h_y nor R's row 1 (9 products fewer). The Q15 R is
// orthonormal to ~2^-15 only, which moves the static pitch by ~0.002 deg against the
// reference (docs/filter.md); |m|^2 - h_z^2 can fall below 0 by those roundings when the
// field is along gravity, and b_x is then 0.
__attribute__((noinline)) void field_terms(Work* k) {
  const int16_t* g = k->r + 6;
  const int16_t hz = q30_to_q15(dot3(g, k->m));
  int32_t bx2 = dot3(k->m, k->m) - mul_ss(hz, hz);
  if (bx2 < 0) bx2 = 0;
  const uint16_t bxu = sqrt_q30_to_q15(static_cast<uint32_t>(bx2));
  const int16_t bx = bxu > 32767u ? static_cast<int16_t>(32767) : static_cast<int16_t>(bxu);
  for (uint8_t i = 0; i < 3; ++i) k->e[i] = q30_to_q15(mac2(bx, k->r[i], hz, g[i]));
  cross_into(k->v, k->e, k->m, true);
  const int16_t dx = sat16(static_cast<int32_t>(k->m[0]) - k->e[0]);
  const int16_t dz = sat16(static_cast<int32_t>(k->m[2]) - k->e[2]);
  k->s += mac2(bx, dx, hz, dz) >> 1;  // |b| |(dx, dz)| < 2^30.5: no overflow
}

#endif

// The bias step (48), bias += zeta 2 u_v dt, taken in batches of kBiasBatch samples: each
// sample adds round(u_v / kBiasBatch) (u_v in Q12) to bias_sum_q12, and every kBiasBatch-th
// moves the bias by that sum times the batch gain zdt (dt_changed). The bias a sample
// subtracts then lags its own steps by at most 7 samples: at the default zeta that is
// under 0.0012 deg/s for 70 ms at 100 Hz, 1e-4 deg of attitude. (The sum of a batch
// mixes the two intervals of a board's alternating dt at the last one's gain: a relative
// 1e-4 of the step.)
const uint8_t kBiasBatchShift = 3;
const uint8_t kBiasBatch = 1u << kBiasBatchShift;
#if defined(__AVR__)
static_assert(kBiasBatch == BIAS_BATCH, "core/avr/ahrs_fx_avr.h");
#endif
#if !defined(__AVR__)
void bias_step(AhrsFx* s, const Work* k) {
  for (uint8_t i = 0; i < 3; ++i) {  // u / 8 rounded, at most 4096
    const int32_t u = (static_cast<int32_t>(k->u[i + 1]) + (kBiasBatch >> 1)) >> kBiasBatchShift;
    s->bias_sum_q12[i] = sat16(s->bias_sum_q12[i] + u);
  }
  if (++s->bias_count < kBiasBatch) return;
  s->bias_count = 0;
  for (uint8_t i = 0; i < 3; ++i) {
    int32_t b = s->gyro_bias_q16[i] + mulhi_round_s16_u32(s->bias_sum_q12[i], s->dtc[s->dt_slot].zdt);
    if (b > (1L << 30)) b = 1L << 30;
    if (b < -(1L << 30)) b = -(1L << 30);
    s->gyro_bias_q16[i] = b;
    s->bias_sum_q12[i] = 0;
  }
}
#endif

// A sigma-delta residue in [-2^15, 2^15) as the state keeps it: offset binary.
FX_INLINE uint16_t resid_ob(int32_t r) { return static_cast<uint16_t>(r + 0x8000); }
FX_INLINE int32_t resid_of(uint16_t ob) { return static_cast<int32_t>(ob) - 0x8000; }

#if !defined(__AVR__)
// p_i = round(t / 2^16), t in Q16 p units with the residue in, to int16 with the new
// residue kept; at most 0.5 rad per axis and step (the first-order step (13) means
// nothing beyond): returns 1 when clamped
uint8_t p_round(AhrsFx* s, Work* k, const AhrsFxDt& d, uint8_t i, int32_t t) {
  int32_t p = (t + 0x8000) >> 16;
  uint8_t clamped = 0;
  if (p >= d.p_max) {
    p = d.p_max;
    clamped = 1;
  } else if (p <= -d.p_max) {
    p = -d.p_max;
    clamped = 1;
  }
  k->p[i] = static_cast<int16_t>(p);
  const int32_t r = t - p * 65536L;
  s->p_resid_q16_ob[i] = resid_ob((r >= -32768 && r <= 32767) ? r : 0);
  return clamped;
}

// p_1..p_3, the body increment (49), (12), (43): the rate (counts, sigma-delta) times kdt
// plus the gradient, rounded to int16 with its residue carried (sigma-delta); p_0, the
// scalar part (the gradient alone), is increment_scalar's. (The AVR keeps t + 2^15, whose
// high word is p and low word the new residue's offset binary; and resid + 2^15 -
// (uint16) bias, whose borrow is -carry.)
__attribute__((noinline)) uint8_t increment(AhrsFx* s, Work* k, const int16_t gyro[3]) {
  AhrsFxDt& d = s->dtc[s->dt_slot];
  // kdt's fraction by sigma-delta: kdt or kdt + 1 this sample, so that the angle
  // integrates kdt + kdt_frac / 256 (kdt alone, truncated, is 2e-5 short at 100 Hz, a
  // heading error that nothing but the field corrects: 0.05 deg RMS over the 100 s of
  // aerobatics in 6-DOF, against 0.004 with the fraction; docs/filter.md)
  const uint16_t acc = static_cast<uint16_t>(d.kdt_acc + d.kdt_frac);
  d.kdt_acc = static_cast<uint8_t>(acc);
  const uint16_t kdt = static_cast<uint16_t>(d.kdt + (acc >> 8));
  uint8_t clamped = 0;
  for (uint8_t i = 1; i < 4; ++i) {
    int32_t t = resid_of(s->p_resid_q16_ob[i]) - mulhi_round_s16_u32(k->u[i], d.bdt);  // (43)
    // (49): rate = counts - bias, to whole counts with the residue carried
    const int32_t bias = s->gyro_bias_q16[i - 1];
    const int32_t acc = resid_of(s->gyro_resid_q16_ob[i - 1]) - static_cast<uint16_t>(bias);
    const int32_t carry = (acc + 32768) >> 16;
    const int16_t rate = sat16(static_cast<int32_t>(gyro[i - 1]) - hi16(bias) + carry);
    s->gyro_resid_q16_ob[i - 1] = resid_ob(acc - carry * 65536L);
    t += mul_su(rate, kdt);  // (12): omega dt / 2, in p units with 16 fraction bits
    clamped |= p_round(s, k, d, i, t);
  }
  return clamped;
}

// p_0, the gradient's scalar part (43), for the samples that measure |q| (integrate)
__attribute__((noinline)) uint8_t increment_scalar(AhrsFx* s, Work* k) {
  const AhrsFxDt& d = s->dtc[s->dt_slot];
  return p_round(s, k, d, 0, resid_of(s->p_resid_q16_ob[0]) - mulhi_round_s16_u32(k->u[0], d.bdt));
}

#endif

// |q| = 1 kept by the increment (docs/filter.md): on 7 samples in 8, p becomes p' with
// 1 + p' = (1 + p) / |1 + p| to second order, so that q + q (x) p' needs no normalisation.
// With b = |p_v|^2 and N = |1 + p| = sqrt((1 + p_0)^2 + b):
//   1 + g  = 1 / N             = 1 - p_0 + p_0^2 - b/2 + 3/2 p_0 b + 3/8 b^2 + O(p^3)
//   1 + p'_0 = (1 + p_0) / N   = 1 - b/2 + p_0 b + 3/8 b^2 + O(p^3),    p'_v = p_v (1 + g).
// With the 16-bit terms below, at the largest steps the bounds let through, |1 + p'| is 1
// within 1.3e-7 and the rotation's angle, which depends on |p'_v| / (1 + p'_0) alone, is
// (1 + p)'s within a relative 1e-7. p' is rounded to p's unit with its residue carried in
// p_resid, as p itself is (sigma-delta), so that its rounding walks neither. What is left
// |q| drifts by until the next measurement (normalize_q: every 8th sample, and wherever
// the bounds fail; k = S - 15 below 4, +-1000 deg/s and beyond at 100 Hz, measures on
// every sample: p's unit is coarser there, and b's high word with it).
const uint8_t kNormEvery = 8;
#if defined(__AVR__)
static_assert(kNormEvery == NORM_EVERY, "core/avr/ahrs_fx_avr.h");
#else
bool normalised_increment(AhrsFx* s, Work* k) {
  const AhrsFxDt& d = s->dtc[s->dt_slot];
  if (++s->norm_count >= kNormEvery) {
    s->norm_count = 0;
    return false;
  }
  if (d.norm_top == 0) return false;
  uint32_t b2 = 0;  // b in units^2 (2^-2S rad^2)
  for (uint8_t i = 1; i < 4; ++i) b2 += static_cast<uint32_t>(mul_ss(k->p[i], k->p[i]));
  const uint16_t h = static_cast<uint16_t>(b2 >> 16);    // b 2^(2k + 14), k = S - 15
  if ((h >> 8) >= d.norm_top) return false;             // b < 2^-9
  // b0 = beta dt u_0 = -p_0, Q24, straight from u_0: bdt = b2 2^16 and norm_bm = b2
  // 2^(9 - k), below 2^14 where dt_changed sets norm_top, so |b0| < 2^13 (2^-11 rad)
  const int16_t b0 = static_cast<int16_t>((static_cast<int32_t>(k->u[0]) * d.norm_bm) >> 16);
  // Q24: B = b / 2 (< 2^14); W = 3/8 b^2 = 3/2 B^2 and p_0^2 from B's and b0's high bytes
  // (within 0.3 of their Q24 units); Ph = -p_0 B in Q32 (|Ph| < 2^11), so that 3/2 p_0 b
  // = -(3 Ph) >> 8 and p_0 b = -Ph >> 7 in Q24
  const int16_t B = static_cast<int16_t>((static_cast<uint32_t>(h) * d.norm_mb) >> 8);
  const int16_t bh = static_cast<int16_t>(B >> 8), bh0 = static_cast<int16_t>(b0 >> 8);
  const int16_t W = static_cast<int16_t>((3 * bh * bh) >> 9);
  const int16_t W0 = static_cast<int16_t>((bh0 * bh0) >> 8);
  const int16_t Ph = static_cast<int16_t>((static_cast<int32_t>(b0) * B) >> 16);
  const int16_t g = static_cast<int16_t>(b0 - B + W + W0 - ((3 * Ph) >> 8));
  for (uint8_t i = 1; i < 4; ++i) {
    const int32_t y = (mul_ss(k->p[i], g) + 128) >> 8;  // p_i g, Q16 units
    const int32_t t = static_cast<int32_t>(s->p_resid_q16_ob[i]) + y;
    s->p_resid_q16_ob[i] = static_cast<uint16_t>(t);
    k->p[i] = sat16(k->p[i] + (t >> 16));
  }
  // p'_0, Q24, to units (2^-S) with its residue carried in p_resid[0] (sigma-delta), so that
  // its rounding does not walk |q|
  const int32_t p0n = -B + W - (Ph >> 7);
  const int32_t t0 = static_cast<int32_t>(s->p_resid_q16_ob[0]) + p0n * d.norm_mk * 256;
  s->p_resid_q16_ob[0] = static_cast<uint16_t>(t0);
  k->p[0] = static_cast<int16_t>(t0 >> 16);
  return true;
}
#endif

// (42): q <- q + q (x) p (Q15 * 2^-S, shifted to Q30 by S - 15), then |q| = 1. Row i of
// the Hamilton product is q . t with t_j = +-p_(i xor j); kSigns marks the minus signs.
#if !defined(__AVR__)
const uint16_t kSigns = 0x428E;
__attribute__((noinline)) void integrate(AhrsFx* s, Work* k, bool normalised) {
  const AhrsFxDt& c = s->dtc[s->dt_slot];
  uint16_t signs = kSigns;
  for (uint8_t i = 0; i < 4; ++i) {
    int16_t t[4];
    for (uint8_t j = 0; j < 4; ++j, signs >>= 1) {
      const int16_t v = k->p[i ^ j];
      t[j] = (signs & 1) ? static_cast<int16_t>(-v) : v;
    }
    const int32_t d = dot4(k->q, t);
    s->q_q30[i] += c.out_shift < 0 ? d * 2 : shr_n(d + c.out_round, static_cast<uint8_t>(c.out_shift));
  }
  if (!normalised) normalize_q(s->q_q30);
}
#endif

// The per-dt constants: p is kept in units of 2^-S rad, S = 30 - sh chosen so that one
// gyro count is 0.5..1 unit (kdt in [2^15, 2^16)); sh is the bit length of k0's high word
// (k0 < 2^32, so sh <= 16). A board's dt alternates between two values (the MPU-9250's
// clock against the AVR's microseconds), so the state keeps sets of them (select_dt) and
// this runs only for a dt whose slot holds another's (on AVR as assembly,
// fx_avr_dt_changed, ~340 cycles against ~520 for this C++).
FX_INLINE uint32_t shr_u32(uint32_t x, uint8_t n) {
  for (; n >= 8; n = static_cast<uint8_t>(n - 8)) x >>= 8;
  for (; n; --n) x >>= 1;
  return x;
}
FX_INLINE uint32_t shl_u32(uint32_t x, uint8_t n) {  // modulo 2^32
  for (; n >= 8; n = static_cast<uint8_t>(n - 8)) x <<= 8;
  for (; n; --n) x <<= 1;
  return x;
}

__attribute__((noinline)) void dt_changed(const AhrsFx* s, AhrsFxDt* d, uint16_t dt) {
#if defined(__AVR__)
  fx_avr_dt_changed(s, d, dt);
#else
  d->dt_us = dt;
  const uint32_t k0 = mulhi_u32_u16(s->gyro_us_q16, dt);  // rpc dt 2^45
  uint8_t sh = 0;                                         // k0 >> sh < 2^16
  uint16_t top = static_cast<uint16_t>(k0 >> 16);
  if (top >= 0x100u) {
    sh = 8;
    top >>= 8;
  }
  for (; top; top >>= 1) ++sh;
  // rpc dt / 2 2^S 2^24 (k0 < 2^(16 + sh)): kdt, Q16, and its next 8 bits
  const uint32_t k24 = sh >= 8 ? shr_u32(k0, static_cast<uint8_t>(sh - 8))
                               : shl_u32(k0, static_cast<uint8_t>(8 - sh));
  d->kdt = static_cast<uint16_t>(k24 >> 8);
  d->kdt_frac = d->kdt == 0xFFFFu ? 0 : static_cast<uint8_t>(k24);  // (kdt + 1 must fit)
  d->kdt_acc = 0x80;
  // beta dt 2^31 -> 2^(31 + 16 - sh) = 2^(S + 17)
  uint32_t bdt = shl_u32(mulhi_u32_u16(s->beta_us_q16, dt), static_cast<uint8_t>(16 - sh));
  // A gain needs no 24 significant bits: in [2^23, 2^24), where the defaults land at 100,
  // 125, 200, 250, 500 and 1000 Hz (not at 333 or 167 Hz: bdt spans an octave with kdt),
  // bdt is rounded to a multiple of 2^16 (8 significant bits, a relative change below
  // 2^-8, which leaves the fidelity as it was: docs/filter.md), so that u bdt / 2^16 is
  // u times bdt's third byte, exact, and the AVR's product is 16 x 8 (inc_t_sub)
  if (bdt >= (1ul << 23) && bdt < (1ul << 24)) bdt = (bdt + 0x8000u) & ~static_cast<uint32_t>(0xFFFF);
  d->bdt = bdt;
  // a batch's gain: its sum of u_v / kBiasBatch (Q12) times kBiasBatch (< 2^23: ahrs_fx.h's
  // largest zeta, dt and rate per count give 2^19 before the shift)
  d->zdt = mulhi_u32_u16(s->zeta_us_q16, dt) << kBiasBatchShift;
  const int8_t out_shift = static_cast<int8_t>(15 - static_cast<int8_t>(sh));
  d->out_shift = out_shift;
  d->out_round = out_shift > 0 ? static_cast<int32_t>(1u << (out_shift - 1)) : 0;
  d->p_max = sh >= 15 ? static_cast<int16_t>(1u << (29 - sh)) : static_cast<int16_t>(32767);
  // normalised_increment's constants, k = out_shift; hi16(|p_v|^2) < 2^(2k + 5), i.e.
  // |p_v| < 2^(S - 4.5), bounds h's high byte: 2^(2k - 3), none from k = 6 on
  d->norm_top = 0;
  d->norm_mb = d->norm_bm = 0;
  d->norm_mk = 0;
  if (out_shift >= 4 && out_shift <= 7) {
    d->norm_mk = static_cast<uint8_t>(1u << (out_shift - 1));
    d->norm_mb = static_cast<uint16_t>(1u << (17 - 2 * out_shift));
    d->norm_bm = static_cast<uint16_t>((bdt >> 16) << (9 - out_shift));
    d->norm_top = out_shift >= 6 ? 0xFF : static_cast<uint8_t>(1u << (2 * out_shift - 3));
    // p_0 from u_0 needs bdt's usual form, b2 2^16 (the default rates), and |p_0 2^24|
    // = |u_0| norm_bm / 2^16 below 2^13: norm_bm below 2^14
    if ((bdt & 0xFF00FFFFul) != 0 || d->norm_bm >= 0x4000u) d->norm_top = 0;
  }
#endif
}

// This sample's constants: the slot of dt's two low bits, recomputed unless it holds dt's
// (a direct-mapped cache: dt and its neighbours each have a slot of their own)
void select_dt(AhrsFx* s, uint16_t dt) {
  s->dt_slot = static_cast<uint8_t>(dt & (kAhrsDtSlots - 1));
  AhrsFxDt* d = &s->dtc[s->dt_slot];
  if (d->dt_us != dt) dt_changed(s, d, dt);
}

// The initial orientation from one sample: the shortest rotation taking the measured
// down direction g onto NED down, q_t = (1 + g_z, g_y, -g_x, 0) / |..|, then a turn about
// NED down that brings the field (or, without one, the nose) to north. That is TRIAD's
// rotation (both put g on down and the field in the north-down plane). Returns whether the
// field was used. Cold path: written for size.
__attribute__((noinline)) bool initial_q(AhrsFx* s, Work* k, bool use_mag) {
  const int16_t* g = k->a;
  const int32_t t[4] = {static_cast<int32_t>(g[2]) + 32768, g[1], -static_cast<int32_t>(g[0]), 0};
  int16_t n[4];
  if (normalize_n(t, 4, n) != kNoExponent) {
    unit_from_normalized(n, 4, k->q);
  } else {  // upside down: half a turn about x
    k->q[0] = k->q[2] = k->q[3] = 0;
    k->q[1] = 32767;
  }
  rotation_rows(k, kRowsAll);
  int16_t cs[2] = {1, 0};  // the reference's horizontal direction in NED, any scale
  for (uint8_t pass = 0; pass < 2; ++pass) {
    int32_t h[2];
    if (use_mag) {
      h[0] = dot3(k->r, k->m);
      h[1] = dot3(k->r + 3, k->m);
    } else {  // the nose: column 0 of R
      h[0] = k->r[0];
      h[1] = k->r[3];
    }
    if (normalize_n(h, 2, cs) != kNoExponent) break;
    if (!use_mag) {  // the nose is vertical too: keep q_t (roll 0)
      cs[0] = 1;
      cs[1] = 0;
      break;
    }
    use_mag = false;
  }
  int16_t u[2];
  unit_from_normalized(cs, 2, u);  // (cos psi, sin psi) of the heading error psi
  // (cos psi/2, sin psi/2) = unit(1 + cos psi, sin psi); psi = 180 deg when that is zero
  const int32_t hv[2] = {static_cast<int32_t>(u[0]) + 32768, u[1]};
  int16_t hn[2], ab[2];
  if (normalize_n(hv, 2, hn) != kNoExponent) {
    unit_from_normalized(hn, 2, ab);
  } else {
    ab[0] = 0;
    ab[1] = 32767;
  }
  // q = (cos psi/2, 0, 0, -sin psi/2) (x) q_t
  const int16_t a = ab[0], b = ab[1], w = k->q[0], x = k->q[1], y = k->q[2], z = k->q[3];
  int32_t* q = s->q_q30;
  q[0] = mac2(a, w, b, z);
  q[1] = mac2(a, x, b, y);
  q[2] = msc2(a, y, b, x);
  q[3] = msc2(a, z, b, w);
  if (q[0] < 0) {
    for (uint8_t i = 0; i < 4; ++i) q[i] = -q[i];
  }
  normalize_q(q);
  return use_mag;
}

// q_q15 = q_q30 rounded, wherever q_q30 has changed (on the AVR the series pass of
// normalize_q writes it as well: renorm_body).
__attribute__((noinline)) void refresh_q15(AhrsFx* s) {
#if defined(__AVR__)
  fx_avr_q15_of4(s->q_q30, s->q_q15);
#else
  for (uint8_t i = 0; i < 4; ++i) s->q_q15[i] = q30_to_q15(s->q_q30[i]);
#endif
}

// The first usable sample, or the first field after starting without one.
__attribute__((noinline)) uint8_t initialise(AhrsFx* s, const ImuRaw& raw, uint8_t flags,
                                             bool accel_ok, bool mag_ok) {
  if (!accel_ok) {
    s->flags = static_cast<uint8_t>(flags | kAhrsInitialising | kAhrsAccelRejected);
    return s->flags;
  }
  Work k;
  unit3(raw.accel, true, k.a);
  if (mag_ok) unit3(raw.mag, false, k.m);
  if (!initial_q(s, &k, mag_ok)) flags |= kAhrsMagUnused | kAhrsHeadingUnaligned;
  refresh_q15(s);
  for (uint8_t i = 0; i < 4; ++i) s->p_resid_q16_ob[i] = resid_ob(0);
  s->flags = flags;
  return flags;
}

}  // namespace

#if defined(__AVR__)
// The C++ that fx_avr_fuse calls: select_dt for a dt that neither slot holds, initialise()
// for the first usable sample (its flags and mode as the assembly found them), and
// normalize_q when a step was too large for the renormalisation's series.
extern "C" void fx_select_dt(void* s, uint16_t dt) { select_dt(static_cast<AhrsFx*>(s), dt); }
extern "C" uint8_t fx_fuse_cold(void* s, const void* raw, uint8_t flags, uint8_t mode) {
  return initialise(static_cast<AhrsFx*>(s), *static_cast<const ImuRaw*>(raw), flags,
                    (mode & FUSE_ACCEL) != 0, (mode & FUSE_MAG) != 0);
}
// (normalize_q's last pass is normally the assembly's series, fx_avr_renorm, which makes
// q_q15 too; the refresh covers one that ends on the reciprocal square root.)
extern "C" void fx_fuse_slow(void* s) {
  AhrsFx* f = static_cast<AhrsFx*>(s);
  normalize_q(f->q_q30);
  refresh_q15(f);
}
#endif

void ahrs_fx_default_settings(AhrsFxSettings* c) {
  c->gyro_fs = 1;
  c->accel_fs = 1;
  c->beta_q16 = 1486;
  c->zeta_q24 = 2536;
  c->accel_rejection_mg = 200;
  c->declination_deg_q16 = 0;
}

void ahrs_fx_init(AhrsFx* s, const AhrsFxSettings* c) {
  s->q_q30[0] = 1L << 30;
  s->q_q30[1] = s->q_q30[2] = s->q_q30[3] = 0;
  refresh_q15(s);
  for (uint8_t i = 0; i < 3; ++i) {
    s->gyro_bias_q16[i] = 0;
    s->gyro_resid_q16_ob[i] = resid_ob(0);
  }
  for (uint8_t i = 0; i < 4; ++i) s->p_resid_q16_ob[i] = resid_ob(0);
  s->flags = kAhrsInitialising;
  s->gyro_us_q16 = gyro_us_q16_for(c->gyro_fs);
  s->beta_us_q16 = mulhi_u32_u16(kBetaC, c->beta_q16);
  s->zeta_us_q16 = mulhi_u32_u16(zeta_c_for(c->gyro_fs), c->zeta_q24);
  for (uint8_t i = 0; i < kAhrsDtSlots; ++i) dt_changed(s, &s->dtc[i], 0);  // (slot 0's)
  s->dt_slot = 0;
  for (uint8_t i = 0; i < 3; ++i) {  // zero counts never fuse, so never match
    s->mag_in[i] = 0;
    s->mag_unit_q15[i] = 0;
    s->bias_sum_q12[i] = 0;
  }
  s->bias_count = 0;
  s->norm_count = 0;
  s->zeta_on = c->zeta_q24 != 0;
  // |f|^2 bounds in counts^2: (1 g -+ rejection)^2, 1 g = 16384 >> AFS_SEL counts
  const uint16_t lsb = static_cast<uint16_t>(16384u >> (c->accel_fs & 3u));
  uint16_t r = c->accel_rejection_mg;
  if (r > 1000u) r = 1000u;
  const uint16_t d = static_cast<uint16_t>(mul_uu(lsb, r) / 1000u);
  const uint16_t lo = static_cast<uint16_t>(lsb - d), hi = static_cast<uint16_t>(lsb + d);
  s->accel_lo = r ? mul_uu(lo, lo) : 1u;
  s->accel_hi = r ? mul_uu(hi, hi) : 0xFFFFFFFFul;
  if (s->accel_lo == 0) s->accel_lo = 1;
  s->declination_deg_q16 = c->declination_deg_q16;
}

void ahrs_fx_quaternion(const AhrsFx* s, int32_t q_q30[4]) {
  for (uint8_t i = 0; i < 4; ++i) q_q30[i] = s->q_q30[i];
}

void ahrs_fx_gyro_bias(const AhrsFx* s, int32_t b[3]) {
  for (uint8_t i = 0; i < 3; ++i) b[i] = s->gyro_bias_q16[i];
}

uint8_t ahrs_fx_update(AhrsFx* s, const ImuRaw& raw, uint32_t dt_us) {
  uint8_t flags = 0;
  uint16_t dt = 65535u;
  if (dt_us > 65535ul) {
    flags |= kAhrsDtClamped;
  } else {
    dt = static_cast<uint16_t>(dt_us);
  }
#if defined(__AVR__)
  // All of what follows in one call of core/avr/ahrs_fx_avr.S, the same integers, with the
  // working set in its own frame; it calls initialise() and the full normalize_q, the C++
  // cold paths, itself (fx_fuse_cold, fx_fuse_slow). (It selects the dt constants before
  // it knows whether initialise() runs, where the C++ below does not: they are a function
  // of dt alone.)
  return fx_avr_fuse(s, &raw, flags, dt);
#else
  const uint8_t keep = static_cast<uint8_t>(s->flags & kAhrsHeadingUnaligned);
  if (saturated(raw.gyro)) flags |= kAhrsGyroSaturated;
  bool accel_ok = true;
  if (saturated(raw.accel)) {
    flags |= kAhrsAccelSaturated;
    accel_ok = false;
  }
  const uint32_t f2 = sumsq3(raw.accel);
  if (f2 < s->accel_lo || f2 > s->accel_hi) accel_ok = false;
  const bool mag_ok = raw.mag_valid && (raw.mag[0] | raw.mag[1] | raw.mag[2]) != 0;
  if (!mag_ok) flags |= kAhrsMagUnused;
  if ((s->flags & kAhrsInitialising) || (keep && accel_ok && mag_ok)) {
    return initialise(s, raw, flags, accel_ok, mag_ok);
  }
  Work k;
  for (uint8_t i = 0; i < 4; ++i) k.u[i] = 0;
  if (!accel_ok) flags |= kAhrsAccelRejected;
  select_dt(s, dt);
  for (uint8_t i = 0; i < 4; ++i) k.q[i] = s->q_q15[i];
  if (accel_ok) {
    unit3(raw.accel, true, k.a);                  // (24)
    rotation_rows(&k, mag_ok ? kRowsField : kRowsGravity);  // (25): e_g = row 2
    if (mag_ok) field_unit(s, raw.mag, dt, k.m);  // (28)
    cross_into(k.v, k.r + 6, k.a, false);         // v = e_g x a
    // s: the radial terms (e_g - d).(e_g - a) + (e_b - b).(e_b - m) in their first order,
    // (a_z - e_g,z) + b.(m - e_b), Q29. Each drops (|e|^2 - e.x) ~ |e - x|^2 / 2, of the
    // second order in the angle between e and the measurement x (|e| = |x| = 1, and
    // |e_b| = |b| = |m|): s only scales the correction (u_v = v / |(s, v)|), never turns
    // it (docs/filter.md).
    // Q29 needs no saturation: |a_z - e_g,z| < 2, and |b.(m - e_b)| < sqrt(2) since |b| <= |m|
    // and the differences are saturated, so |s| < 3.5
    k.s = (static_cast<int32_t>(k.a[2]) - k.r[8]) * 16384L;
    if (mag_ok) field_terms(&k);                  // (45), (46), (29)
    const int32_t g32[4] = {k.s, k.v[0], k.v[1], k.v[2]};
    int16_t gs[4];
    if (normalize_n(g32, 4, gs) != kNoExponent) unit_from_normalized(gs, 4, k.u);  // (44)
  }
  if (s->zeta_on && accel_ok) bias_step(s, &k);  // (47), (48)
  uint8_t clamped = increment(s, &k, raw.gyro);              // (49), (12), (43): p_v
  const bool normalised = normalised_increment(s, &k);        // p' from p_v and u_0, or
  if (!normalised) clamped |= increment_scalar(s, &k);        // p_0, |q| measured in (42)
  if (clamped) flags |= kAhrsDtClamped;
  integrate(s, &k, normalised);                               // (42)
  refresh_q15(s);
  s->flags = static_cast<uint8_t>(flags | keep);
  return s->flags;
#endif
}

}  // namespace fx
