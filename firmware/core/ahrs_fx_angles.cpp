// Quaternion -> ZYX yaw, pitch, roll in degrees Q16.16 (ahrs_fx.h), as
// host/fixahrs/reference.py's ypr_deg_from_q.
//
// For q = q_z(psi) q_y(theta) q_x(phi), with half angles of the sums:
//   w - y = M cos(a), z + x = M sin(a),  a = (psi + phi)/2, M = cos(t/2) - sin(t/2)
//   w + y = P cos(b), z - x = P sin(b),  b = (psi - phi)/2, P = cos(t/2) + sin(t/2)
// so yaw = a + b and roll = a - b come from two atan2 of sums of quaternion components:
// no products, and the int32 components carry their full precision into atan2, which is
// scale-free. That keeps yaw and roll accurate right up to +-90 deg pitch, where only
// their difference (or sum) is defined; at exactly +-90 deg roll is 0.
// Pitch: M = cos(t/2) - sin(t/2) = sqrt(2) sin(45 - t/2) and P = sqrt(2) cos(45 - t/2), so
// theta = 2 atan2(P, M) - 90 deg; M and P are taken as the lengths of those component sums,
// which keep their relative precision where sin(theta) would not (near +-90 deg it is flat
// and a step of ds costs sqrt(2 ds)).
#include "core/ahrs_fx.h"
#include "core/fx_math.h"

namespace fx {

#if defined(__AVR__)
// The C below in assembly (avr-gcc's version spends more on saving registers and on
// 32-bit sign and octant logic than on the three atan2): the three atan2 are
// fx_atan2_avr (fx_atan.cpp); ypr doubles as scratch once q is read.
//   r24:r25 q, r20..r23 declination, r18:r19 ypr (the avr-gcc ABI)
//   ypr[0] = declination, ypr[1] = (px, then a), ypr[2] = (py, then Lm) until the end
//   r8 bit 6: max_m = 0, bit 7: max_p = 0 (fx_atan2_avr sets bit 7); bit 3: no g wanted
__attribute__((naked)) void ahrs_fx_angles_of(const int32_t*, int32_t, int32_t*) {
  __asm__ volatile(R"(
  ; r24..r27 = ((r2..r5 & ~0xFF) r20:r21) >> 16 (r9 = 0): the byte of m0 would only carry
  .macro mulhi_mg
  mul   r3, r21
  movw  r24, r0
  mul   r5, r21
  movw  r26, r0
  mul   r3, r20
  add   r24, r1
  adc   r25, r9
  adc   r26, r9
  adc   r27, r9
  mul   r4, r20
  add   r24, r0
  adc   r25, r1
  adc   r26, r9
  adc   r27, r9
  mul   r4, r21
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  mul   r5, r20
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  clr   r1
  .endm
  push  r2
  push  r3
  push  r4
  push  r5
  push  r8
  push  r9
  push  r12
  push  r13
  push  r14
  push  r15
  push  r16
  push  r17
  push  r28
  push  r29
  movw  r28, r18
  movw  r30, r24
  movw  r2, r20
  movw  r4, r22
  ; every load before the first store: ypr may be q
  ldd   r12, Z+0
  ldd   r13, Z+1
  ldd   r14, Z+2
  ldd   r15, Z+3
  ldd   r24, Z+8
  ldd   r25, Z+9
  ldd   r26, Z+10
  ldd   r27, Z+11
  ldd   r16, Z+4
  ldd   r17, Z+5
  ldd   r18, Z+6
  ldd   r19, Z+7
  movw  r20, r12
  movw  r22, r14
  add   r20, r24
  adc   r21, r25
  adc   r22, r26
  adc   r23, r27
  sub   r12, r24
  sbc   r13, r25
  sbc   r14, r26
  sbc   r15, r27
  ldd   r24, Z+12
  ldd   r25, Z+13
  ldd   r26, Z+14
  ldd   r27, Z+15
  ; px = q0 + q2 -> ypr[1]; mx = q0 - q2 (r12..r15)
  std   Y+4, r20
  std   Y+5, r21
  std   Y+6, r22
  std   Y+7, r23
  ; py = q3 - q1 -> ypr[2]; my = q3 + q1 (r16..r19)
  movw  r20, r24
  movw  r22, r26
  sub   r20, r16
  sbc   r21, r17
  sbc   r22, r18
  sbc   r23, r19
  add   r16, r24
  adc   r17, r25
  adc   r18, r26
  adc   r19, r27
  std   Y+8, r20
  std   Y+9, r21
  std   Y+10, r22
  std   Y+11, r23
  std   Y+0, r2
  std   Y+1, r3
  std   Y+2, r4
  std   Y+3, r5
  ; a = atan2(my, mx), Lm = max_m g_m >> 16
  clr   r8
  call  fx_atan2_avr
  lsr   r8
  mulhi_mg
  ldd   r12, Y+4
  ldd   r13, Y+5
  ldd   r14, Y+6
  ldd   r15, Y+7
  std   Y+4, r16
  std   Y+5, r17
  std   Y+6, r18
  std   Y+7, r19
  ldd   r16, Y+8
  ldd   r17, Y+9
  ldd   r18, Y+10
  ldd   r19, Y+11
  std   Y+8, r24
  std   Y+9, r25
  std   Y+10, r26
  std   Y+11, r27
  ; b = atan2(py, px), Lp = max_p g_p >> 16 (r24..r27)
  call  fx_atan2_avr
  mulhi_mg
  ldd   r12, Y+4
  ldd   r13, Y+5
  ldd   r14, Y+6
  ldd   r15, Y+7
  ; a = b if max_m = 0, else b = a if max_p = 0
  sbrs  r8, 6
  rjmp  2f
  movw  r12, r16
  movw  r14, r18
  rjmp  3f
2:
  sbrs  r8, 7
  rjmp  3f
  movw  r16, r12
  movw  r18, r14
3:
  ; yaw = wrap180(a + b + declination); the bounds' low words are 0, so the high words decide
  ldd   r20, Y+0
  ldd   r21, Y+1
  ldd   r22, Y+2
  ldd   r23, Y+3
  add   r20, r12
  adc   r21, r13
  adc   r22, r14
  adc   r23, r15
  add   r20, r16
  adc   r21, r17
  adc   r22, r18
  adc   r23, r19
  rcall 7f
  std   Y+0, r20
  std   Y+1, r21
  std   Y+2, r22
  std   Y+3, r23
  ; roll = wrap180(a - b)
  movw  r20, r12
  movw  r22, r14
  sub   r20, r16
  sbc   r21, r17
  sbc   r22, r18
  sbc   r23, r19
  rcall 7f
  ldd   r12, Y+8
  ldd   r13, Y+9
  ldd   r14, Y+10
  ldd   r15, Y+11
  std   Y+8, r20
  std   Y+9, r21
  std   Y+10, r22
  std   Y+11, r23
  ; pitch = 2 atan2(Lp, Lm) - 90
  movw  r16, r24
  movw  r18, r26
  clr   r8
  set
  bld   r8, 3
  call  fx_atan2_avr_nonneg
  lsl   r16
  rol   r17
  rol   r18
  rol   r19
  subi  r18, 0x5A
  sbci  r19, 0
  std   Y+4, r16
  std   Y+5, r17
  std   Y+6, r18
  std   Y+7, r19
  pop   r29
  pop   r28
  pop   r17
  pop   r16
  pop   r15
  pop   r14
  pop   r13
  pop   r12
  pop   r9
  pop   r8
  pop   r5
  pop   r4
  pop   r3
  pop   r2
  ret

  ; wrap180 of r20..r23: -= 360 while >= 180, += 360 while < -180 (deg Q16: 0xB4 = 180,
  ; 0x168 = 360 in the high word)
7:
  cpi   r22, 0xB4
  cpc   r23, r9
  brlt  8f
  subi  r22, 0x68
  sbci  r23, 0x01
  rjmp  7b
8:
  ldi   r30, 0xFF
  cpi   r22, 0x4C
  cpc   r23, r30
  brge  10f
  subi  r22, 0x98
  sbci  r23, 0xFE
  rjmp  8b
10:
  ret

)");
}
#else
namespace {

const int32_t kDeg90 = 90L << 16;
const int32_t kDeg180 = 180L << 16;
const int32_t kDeg360 = 360L << 16;

int32_t wrap180(int32_t d) {
  while (d >= kDeg180) d -= kDeg360;
  while (d < -kDeg180) d += kDeg360;
  return d;
}

}  // namespace

void ahrs_fx_angles_of(const int32_t q[4], int32_t declination_deg_q16, int32_t ypr[3]) {
  const int32_t mx = q[0] - q[2], my = q[3] + q[1];
  const int32_t px = q[0] + q[2], py = q[3] - q[1];
  Atan2Norm nm, np;  // the lengths of (mx, my) and (px, py)
  int32_t a = atan2_deg_q16(my, mx, &nm);
  int32_t b = atan2_deg_q16(py, px, &np);
  if (nm.max == 0) {
    a = b;
  } else if (np.max == 0) {
    b = a;
  }
  ypr[0] = wrap180(a + b + declination_deg_q16);
  // theta = 2 atan2(P, M) - 90 with P = |(w + y, z - x)| = max_p g_p c and
  // M = |(w - y, z + x)| = max_m g_m c (c = sqrt(2)/65535, from the two atan2 above);
  // atan2 is scale-free, so it is fed max_p g_p and max_m g_m (< 2^31: max < 1.42 2^30),
  // each max without its low byte (two products fewer): an error below 2^8 where the
  // larger of P, M is above 2^30 (M^2 + P^2 = 2 |q|^2), 3e-5 deg at most.
  const uint32_t kHigh24 = 0xFFFFFF00u;
  ypr[1] = 2 * atan2_deg_q16(static_cast<int32_t>(mulhi_u32_u16(np.max & kHigh24, np.g)),
                             static_cast<int32_t>(mulhi_u32_u16(nm.max & kHigh24, nm.g))) -
           kDeg90;
  ypr[2] = wrap180(a - b);
}

#endif

}  // namespace fx
