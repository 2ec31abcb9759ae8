// atan2 and asin in degrees Q16.16 (fx_math.h): octant reduction, t = y/x by a reciprocal
// seed and one Newton step applied to the quotient, then atan(t) by linear interpolation
// in a 65-node table. The tables come from `python3 firmware/core/fx_coeffs.py --atan`
// (the seed from fx_coeffs.py without options).
//
// Error budget (rad): interpolation 9.9e-6 (minimax nodes), x rounded to 16 bits 3.8e-6,
// y's dropped low byte, the Newton step's residue (2e-3)^2 and the table rounding together
// up to ~3e-6: 0.0011 deg measured (tests/test_fixed_point.py allows 0.003).
//
// The C below is the definition (and the host twin's code); on AVR the same steps are one
// assembly routine, fx_atan2_avr, which ahrs_fx_angles.cpp calls too. tests/test_twin.py
// checks the two agree bit for bit.
#include "core/fx_math.h"

// On AVR the tables are read by the assembly, by these names: global symbols (not in an
// anonymous namespace), so that link-time optimisation can neither drop nor rename them.
#if defined(__AVR__)
#define FX_ASM_NAME(s) __asm__(s) __attribute__((used))
#else
#define FX_ASM_NAME(s)
#endif

namespace fx {

namespace atan_tables {

// Seed lines A - B x (Q14) of 1/x on [0.5, 1) in 8 equal segments, error 2e-3.
extern const uint16_t kRecipSeed[16] FX_ASM_NAME("fx_recip_seed") FX_ROM = {
    61808, 58179, 55279, 46555, 50000, 38098, 45642, 31753,
    41983, 26870, 38868, 23034, 36183, 19964, 33846, 17469};

// (180/pi) atan(i/64) in degrees Q16, i = 0..64, as low word and high byte (the values
// reach 45 deg = 2949120; consecutive ones differ by less than 2^16).
extern const uint16_t kAtanLo[65] FX_ASM_NAME("fx_atan_lo") FX_ROM = {
    0, 58629, 51747, 44785, 37748, 30596, 23303, 15841, 8184, 304, 57712, 49311,
    40613, 31594, 22231, 12503, 2389, 57405, 46459, 35071, 23224, 10900, 63622, 50305,
    36470, 22107, 7204, 57289, 41280, 24707, 7561, 55373, 37067, 18174, 64228, 44152,
    23483, 2218, 45894, 23439, 390, 42284, 18051, 58768, 33361, 7378, 46346, 19215,
    57040, 28779, 65480, 36112, 6176, 41260, 10245, 44268, 12205, 45192, 12106, 44089,
    9999, 41006, 5949, 36007, 6
};
extern const uint8_t kAtanHi[65] FX_ASM_NAME("fx_atan_hi") FX_ROM = {
    0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 8, 9,
    10, 11, 12, 13, 14, 14, 15, 16, 17, 18, 18, 19,
    20, 21, 22, 22, 23, 24, 25, 25, 26, 27, 27, 28,
    29, 30, 30, 31, 32, 32, 33, 33, 34, 35, 35, 36,
    36, 37, 37, 38, 39, 39, 40, 40, 41, 41, 42, 42,
    43, 43, 44, 44, 45
};

// 65535 sqrt((1 + t^2)/2) at t = i/64: |(x, y)| / max(|x|, |y|), up to the factor
// 65535 / sqrt(2), with t = min/max.
extern const uint16_t kNormG[65] FX_ASM_NAME("fx_norm_g") FX_ROM = {
    46340, 46345, 46362, 46390, 46430, 46481, 46543, 46616, 46700, 46795, 46902, 47019,
    47147, 47286, 47435, 47595, 47766, 47946, 48137, 48338, 48550, 48770, 49001, 49241,
    49491, 49749, 50017, 50294, 50580, 50875, 51178, 51489, 51809, 52137, 52473, 52816,
    53168, 53526, 53892, 54266, 54646, 55033, 55427, 55827, 56234, 56648, 57067, 57493,
    57924, 58362, 58805, 59253, 59707, 60166, 60631, 61100, 61575, 62054, 62538, 63026,
    63519, 64016, 64518, 65024, 65534
};

}  // namespace atan_tables

namespace {

using namespace atan_tables;

#if !defined(__AVR__)
FX_INLINE uint8_t rom_u8(const uint8_t* p) { return *p; }
FX_INLINE uint32_t umul(uint16_t a, uint16_t b) { return static_cast<uint32_t>(a) * b; }
FX_INLINE int32_t smul(int16_t a, uint16_t b) {
  return static_cast<int32_t>(a) * static_cast<int32_t>(b);
}

const int32_t kDeg90 = 90L << 16;
const int32_t kDeg180 = 180L << 16;

FX_INLINE uint32_t abs32u(int32_t v) {
  return v < 0 ? 0u - static_cast<uint32_t>(v) : static_cast<uint32_t>(v);
}

// atan(ay / ax) in degrees Q16 for ax >= ay, ax > 0, and *g = kNormG at t = ay / ax:
//   ax -> [2^31, 2^32) and ay with it (whole bytes, then bits: no bits lost), x = ax / 2^32
//   rounded to 16 bits; r ~ 1/x (Q14) from the seed; e = 1 - x r (Q22); t = y r (1 + e)
//   (Q30; y's low byte adds less than 2^-22 and is left out); t in Q22, rounded: the table
//   index in the high word, the fraction between the nodes in the low one.
uint32_t atan_octant(uint32_t ax, uint32_t ay, uint16_t* g) {
  // ax -> [2^31, 2^32), ay with it (no bits lost): whole bytes, then bits.
  while (!(ax >> 24)) {
    ax <<= 8;
    ay <<= 8;
  }
  while (!(ax & 0x80000000ul)) {
    ax <<= 1;
    ay <<= 1;
  }
  const uint16_t x16 = ax >= 0xFFFF8000u ? static_cast<uint16_t>(0xFFFFu) : hi16u(ax + 0x8000u);
  // r ~ 1/x (Q14) from the seed, e = 1 - x r (Q22), then t = y r (1 + e) (Q30); y's low
  // byte adds less than 2^-22 to t and is left out.
  const uint16_t* s = kRecipSeed + 2 * ((x16 >> 12) & 7u);
  const uint16_t r = static_cast<uint16_t>(rom_u16(s) - hi16u(umul(rom_u16(s + 1), x16)));
  const int16_t e = static_cast<int16_t>((0x40000000ul - umul(x16, r)) >> 8);
  uint32_t t = umul(hi16u(ay), r) + (umul(static_cast<uint8_t>(ay >> 8), r) >> 8);
  const int32_t c = smul(e, hi16u(t << 1)) >> 8;  // t e, Q29 (Q22 x Q15 >> 8)
  t += static_cast<uint32_t>(c * 2);
  // t in Q22: the table index in the high word, the fraction between nodes in the low.
  t = (t + 0x80u) >> 8;
  if (t > 0x3FFFFFul) t = 0x3FFFFFul;
  const uint8_t i = static_cast<uint8_t>(t >> 16);
  const uint16_t f = static_cast<uint16_t>(t);
  const uint16_t g0 = rom_u16(kNormG + i);
  *g = static_cast<uint16_t>(g0 + hi16u(umul(static_cast<uint16_t>(rom_u16(kNormG + i + 1) - g0), f)));
  const uint16_t lo = rom_u16(kAtanLo + i);
  const uint32_t a0 = (static_cast<uint32_t>(rom_u8(kAtanHi + i)) << 16) | lo;
  return a0 + hi16u(umul(static_cast<uint16_t>(rom_u16(kAtanLo + i + 1) - lo), f));
}
#endif

}  // namespace

#if !defined(__AVR__)
int32_t atan2_deg_q16(int32_t y, int32_t x, Atan2Norm* n) {
  uint32_t ax = abs32u(x), ay = abs32u(y);
  const bool xneg = x < 0, yneg = y < 0, swap = ay > ax;
  if (swap) {
    const uint32_t v = ax;
    ax = ay;
    ay = v;
  }
  int32_t a = 0;
  uint16_t g = 0;
  if (ax != 0) {
    a = static_cast<int32_t>(atan_octant(ax, ay, &g));
    if (swap) a = kDeg90 - a;
    if (xneg) a = kDeg180 - a;
    if (yneg && a != kDeg180) a = -a;  // (-180, 180]
  }
  if (n) {
    n->max = ax;
    n->g = g;
  }
  return a;
}

#else
// atan2_deg_q16 in registers (avr-gcc spills most of the C's 32-bit values to the stack):
//   in:  x in r12..r15, y in r16..r19, r8 bit 3 set if g is not wanted (bits 4-6 kept);
//   out: the angle in r16..r19, max = max(|x|, |y|) in r2..r5, g in r20:r21;
//        r8 bits 0..2 = x < 0, y < 0, swapped, bit 7 set if max = 0; r9 = 0; r0, r22..r27, r30, r31 clobbered.
// fx_atan2_avr_nonneg: the same for x, y >= 0, entered with r8 bits 0, 1 clear and r9 = 0.
// Core registers: ax r12..r15, ay r16..r19, t r24..r27, p r20..r23, r in Z, zero in r9.
extern "C" __attribute__((naked, used)) void fx_atan2_avr() {
  __asm__ volatile(R"(
  clr   r9
  bst   r15, 7
  bld   r8, 0
  bst   r19, 7
  bld   r8, 1
  ; |x|: com sets the carry, which adds the 1
  sbrs  r15, 7
  rjmp  11f
  com   r12
  com   r13
  com   r14
  com   r15
  adc   r12, r9
  adc   r13, r9
  adc   r14, r9
  adc   r15, r9
11:
  sbrs  r19, 7
  rjmp  12f
  com   r19
  com   r18
  com   r17
  neg   r16
  sbci  r17, 0xFF
  sbci  r18, 0xFF
  sbci  r19, 0xFF
12:
  ; swap if ay > ax (the entry for x, y >= 0)
.global fx_atan2_avr_nonneg
fx_atan2_avr_nonneg:
  clt
  cp    r12, r16
  cpc   r13, r17
  cpc   r14, r18
  cpc   r15, r19
  brsh  13f
  movw  r24, r12
  movw  r26, r14
  movw  r12, r16
  movw  r14, r18
  movw  r16, r24
  movw  r18, r26
  set
13:
  bld   r8, 2
  movw  r2, r12
  movw  r4, r14
  ; (0, 0): angle 0 (ay = 0 already), g 0
  mov   r20, r12
  or    r20, r13
  or    r20, r14
  or    r20, r15
  brne  1f
  clr   r21
  set
  bld   r8, 7
  ret
  ; ax, ay << 8 while the top byte of ax is 0, then << 1 until its top bit is set
1:
  tst   r15
  brmi  3f
  brne  2f
  mov   r15, r14
  mov   r14, r13
  mov   r13, r12
  clr   r12
  mov   r19, r18
  mov   r18, r17
  mov   r17, r16
  clr   r16
  rjmp  1b
2:
  lsl   r16
  rol   r17
  rol   r18
  rol   r19
  lsl   r12
  rol   r13
  rol   r14
  rol   r15
  brpl  2b
  ; x = D:C of ax, + 1 if bit 15 is set, saturated at 0xFFFF
3:
  sbrs  r13, 7
  rjmp  4f
  inc   r14
  brne  4f
  inc   r15
  brne  4f
  dec   r14
  dec   r15
4:
  ; seed: Z = kRecipSeed + 4 ((x >> 12) & 7); r = A - hi16(B x), into Z once read
  mov   r30, r15
  swap  r30
  andi  r30, 7
  lsl   r30
  lsl   r30
  clr   r31
  subi  r30, lo8(-(fx_recip_seed))
  sbci  r31, hi8(-(fx_recip_seed))
  lpm   r22, Z+
  lpm   r23, Z+
  lpm   r20, Z+
  lpm   r21, Z
  mul   r21, r15
  movw  r26, r0
  mul   r20, r14
  movw  r24, r0
  mul   r21, r14
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  mul   r20, r15
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  sub   r22, r26
  sbc   r23, r27
  movw  r30, r22
  ; e = bytes 1..2 of -(x r), into p's low word
  mul   r14, r30
  movw  r24, r0
  mul   r15, r31
  movw  r26, r0
  mul   r15, r30
  add   r25, r0
  adc   r26, r1
  mul   r14, r31
  add   r25, r0
  adc   r26, r1
  clr   r20
  clr   r21
  cp    r9, r24
  sbc   r20, r25
  sbc   r21, r26
  ; t = hi16(ay) r + (byte 1 of ay) r >> 8
  mul   r19, r31
  movw  r26, r0
  mul   r18, r30
  movw  r24, r0
  mul   r19, r30
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  mul   r18, r31
  add   r25, r0
  adc   r26, r1
  adc   r27, r9
  mul   r17, r30
  mov   r16, r1
  mul   r17, r31
  add   r16, r0
  adc   r1, r9
  add   r24, r16
  adc   r25, r1
  adc   r26, r9
  adc   r27, r9
  ; th = hi16(t << 1) into p's high word; c = e th (signed x unsigned) into ax
  movw  r22, r26
  mov   r0, r25
  lsl   r0
  rol   r22
  rol   r23
  mulsu r21, r23
  movw  r14, r0
  mul   r20, r22
  movw  r12, r0
  mulsu r21, r22
  sbc   r15, r9
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  mul   r20, r23
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  ; t += 2 (c >> 8)
  lsl   r13
  rol   r14
  rol   r15
  sbc   r12, r12
  add   r24, r13
  adc   r25, r14
  adc   r26, r15
  adc   r27, r12
  ; t = (t + 0x80) >> 8: i = D, f = C:B; i >= 64 (t >= 1) -> 63, 0xFFFF
  lsl   r24
  adc   r25, r9
  adc   r26, r9
  adc   r27, r9
  cpi   r27, 64
  brlo  5f
  ldi   r27, 63
  ldi   r26, 0xFF
  ldi   r25, 0xFF
5:
  ; g = G[i] + hi16((G[i + 1] - G[i]) f), in p's low word (not wanted: flag bit 3)
  sbrc  r8, 3
  rjmp  6f
  mov   r30, r27
  lsl   r30
  clr   r31
  subi  r30, lo8(-(fx_norm_g))
  sbci  r31, hi8(-(fx_norm_g))
  lpm   r20, Z+
  lpm   r21, Z+
  lpm   r22, Z+
  lpm   r23, Z
  sub   r22, r20
  sbc   r23, r21
  mul   r23, r26
  movw  r14, r0
  mul   r22, r25
  movw  r12, r0
  mul   r23, r25
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  mul   r22, r26
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  add   r20, r14
  adc   r21, r15
6:
  ; angle = (Hi[i] << 16 | Lo[i]) + hi16((Lo[i + 1] - Lo[i]) f), in ay
  mov   r30, r27
  lsl   r30
  clr   r31
  subi  r30, lo8(-(fx_atan_lo))
  sbci  r31, hi8(-(fx_atan_lo))
  lpm   r16, Z+
  lpm   r17, Z+
  lpm   r22, Z+
  lpm   r23, Z
  sub   r22, r16
  sbc   r23, r17
  mov   r30, r27
  clr   r31
  subi  r30, lo8(-(fx_atan_hi))
  sbci  r31, hi8(-(fx_atan_hi))
  lpm   r18, Z
  clr   r19
  mul   r23, r26
  movw  r14, r0
  mul   r22, r25
  movw  r12, r0
  mul   r23, r25
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  mul   r22, r26
  add   r13, r0
  adc   r14, r1
  adc   r15, r9
  add   r16, r14
  adc   r17, r15
  adc   r18, r9
  clr   __zero_reg__
  ; the octant: 90 - a if swapped, 180 - a if x < 0, -a if y < 0 unless a = 180
  sbrs  r8, 2
  rjmp  14f
  com   r19
  com   r18
  com   r17
  neg   r16
  sbci  r17, 0xFF
  sbci  r18, 0xFF
  sbci  r19, 0xFF
  subi  r18, 0xA6
  sbci  r19, 0xFF
14:
  sbrs  r8, 0
  rjmp  15f
  com   r19
  com   r18
  com   r17
  neg   r16
  sbci  r17, 0xFF
  sbci  r18, 0xFF
  sbci  r19, 0xFF
  subi  r18, 0x4C
  sbci  r19, 0xFF
15:
  sbrs  r8, 1
  ret
  cpi   r16, 0
  cpc   r17, r9
  ldi   r30, 0xB4
  cpc   r18, r30
  cpc   r19, r9
  breq  16f
  com   r19
  com   r18
  com   r17
  neg   r16
  sbci  r17, 0xFF
  sbci  r18, 0xFF
  sbci  r19, 0xFF
16:
  ret
)");
}

int32_t atan2_deg_q16(int32_t y, int32_t x, Atan2Norm* n) {
  register int32_t rx __asm__("r12") = x;
  register int32_t ry __asm__("r16") = y;
  register uint32_t rmax __asm__("r2");
  register uint16_t rg __asm__("r20");
  register uint8_t rf __asm__("r8") = 0;
  __asm__("call  fx_atan2_avr"
          : "+r"(ry), "+r"(rx), "=r"(rmax), "=r"(rg), "+r"(rf)
          :
          : "r9", "r22", "r23", "r24", "r25", "r26", "r27", "r30", "r31");
  if (n) {
    n->max = rmax;
    n->g = rg;
  }
  return ry;
}
#endif

int32_t asin_deg_q16(int16_t s_q15) {
  // asin(s) = atan2(s, sqrt(1 - s^2)); (1 - s)(1 + s) exactly, in Q30
  const int32_t s = s_q15;
  const uint32_t c2 = static_cast<uint32_t>(32768L - s) * static_cast<uint32_t>(32768L + s);
  return atan2_deg_q16(s, sqrt_q30_to_q15(c2));
}

}  // namespace fx
