// Fixed-point functions of the filter core; see fx_math.h for the formats. The seed
// constants come from firmware/core/fx_coeffs.py; atan2 and asin are in fx_atan.cpp.
#include "core/fx_math.h"

// 1/sqrt nodes (below); C linkage so that core/avr/ahrs_fx_avr.S reads them too.
extern "C" const uint16_t fx_rsqrt_node[129] FX_ROM = {
    65535, 65030, 64534, 64051, 63578, 63116, 62663, 62221, 61787, 61362, 60946, 60539,
    60139, 59747, 59363, 58986, 58616, 58253, 57897, 57547, 57204, 56866, 56535, 56209,
    55888, 55574, 55264, 54959, 54660, 54365, 54075, 53790, 53509, 53233, 52960, 52692,
    52428, 52168, 51911, 51659, 51410, 51164, 50923, 50684, 50449, 50217, 49988, 49762,
    49540, 49320, 49103, 48889, 48678, 48470, 48264, 48061, 47860, 47662, 47466, 47273,
    47082, 46893, 46707, 46522, 46340, 45982, 45633, 45291, 44957, 44630, 44310, 43997,
    43690, 43390, 43096, 42807, 42525, 42248, 41976, 41709, 41448, 41191, 40939, 40692,
    40449, 40210, 39976, 39746, 39519, 39296, 39078, 38862, 38650, 38442, 38237, 38035,
    37837, 37641, 37449, 37259, 37072, 36888, 36707, 36528, 36352, 36179, 36008, 35839,
    35673, 35509, 35347, 35187, 35030, 34875, 34721, 34570, 34421, 34273, 34128, 33984,
    33842, 33702, 33564, 33427, 33292, 33158, 33027, 32896, 32768};

namespace fx {

int16_t sat16(int32_t x) {
  if (x > 32767) return 32767;
  if (x < -32768) return -32768;
  return static_cast<int16_t>(x);
}

int16_t q30_to_q15(int32_t x) {
  if (x >= 0x3FFFC000L) return 32767;
  if (x < -0x40000000L) return -32768;
  return static_cast<int16_t>(shr15(x + 0x4000));
}

int32_t mulhi_s16_u32(int16_t a, uint32_t b) {
  return mul_su(a, static_cast<uint16_t>(b >> 16)) + (mul_su(a, static_cast<uint16_t>(b)) >> 16);
}

int32_t mulhi_round_s16_u32(int16_t a, uint32_t b) {
  return mul_su(a, static_cast<uint16_t>(b >> 16)) +
         ((mul_su(a, static_cast<uint16_t>(b)) + 0x8000) >> 16);
}

int32_t mulhi_s32_s16(int32_t a, int16_t b) {
  return mul_ss(static_cast<int16_t>(a >> 16), b) +
         (mul_su(b, static_cast<uint16_t>(a)) >> 16);
}

uint32_t mulhi_u32_u16(uint32_t a, uint16_t b) {
  return mul_uu(static_cast<uint16_t>(a >> 16), b) + (mul_uu(static_cast<uint16_t>(a), b) >> 16);
}

FX_INLINE uint32_t abs32u(int32_t v) {
  return v < 0 ? 0u - static_cast<uint32_t>(v) : static_cast<uint32_t>(v);
}

// x >> n (n >= 0), whole bytes first.
int32_t shr_n(int32_t x, uint8_t n) {
  for (; n >= 8; n = static_cast<uint8_t>(n - 8)) x >>= 8;
  while (n--) x >>= 1;
  return x;
}

// Block floating point: out = round(in 2^-e) with the largest magnitude in [2^14, 2^15);
// returns e, or kNoExponent (nothing written) when all are zero.
int8_t normalize_n(const int32_t* in, uint8_t n, int16_t* out) {
  uint32_t mx = 0;
  for (uint8_t i = 0; i < n; ++i) mx |= abs32u(in[i]);
  if (mx == 0) return kNoExponent;
  uint8_t r = 0;
  for (; mx >= 0x800000ul; mx >>= 8) r = static_cast<uint8_t>(r + 8);
  for (; mx >= 0x8000ul; mx >>= 1) ++r;
  uint8_t l = 0;
  for (; mx < 0x4000ul; mx <<= 1) ++l;
  for (uint8_t i = 0; i < n; ++i) {
    const int32_t x = r ? (shr_n(in[i], static_cast<uint8_t>(r - 1)) + 1) >> 1 : in[i];  // rounded
    uint16_t v = x > 32767 ? 32767u : static_cast<uint16_t>(x);
    for (uint8_t j = 0; j < l; ++j) v = static_cast<uint16_t>(v << 1);  // (|x| < 2^14 here)
    out[i] = static_cast<int16_t>(v);
  }
  return static_cast<int8_t>(r - l);
}

// (a * b) >> 16, floored; a signed 32, b unsigned 16.
int32_t mulhi_s32_u16(int32_t a, uint16_t b) {
  return mul_su(hi16(a), b) + static_cast<int32_t>(mul_uu(static_cast<uint16_t>(a), b) >> 16);
}

namespace {

FX_INLINE uint32_t shl2(uint32_t x) {
  x <<= 1;
  FX_BARRIER(x);
  return x << 1;
}

// x >> n for any n < 32, bytes first, then single bits.
uint32_t shr_var(uint32_t x, uint8_t n) {
  while (n >= 8) {
    x >>= 8;
    n = static_cast<uint8_t>(n - 8);
  }
  while (n--) x >>= 1;
  return x;
}

// 1/sqrt(x) in Q15 for x16 = x * 2^16 in [2^14, 2^16), interpolated between 129 nodes
// (fx_rsqrt_node: 64 per octave, 1/256 apart below x = 1/2 and 1/128 above; minimax for
// relative error, firmware/core/fx_coeffs.py): y = a - (a - b) t with t the position
// between nodes a and b in Q16, rounded. Error < 4.2e-5 relative for every x16 (the Q15
// output's own half LSB is 1.5e-5 at y = 1); the first node is clamped to 0xFFFF.
uint16_t rsqrt_core_q15(uint16_t x16) {
  uint8_t i;
  uint16_t t;
  if (x16 & 0x8000u) {
    i = static_cast<uint8_t>(64 + ((x16 >> 9) & 63u));
    t = static_cast<uint16_t>((x16 & 0x1FFu) << 7);
  } else {
    i = static_cast<uint8_t>((x16 >> 8) & 63u);
    t = static_cast<uint16_t>((x16 & 0xFFu) << 8);
  }
  const uint16_t a = rom_u16(fx_rsqrt_node + i), b = rom_u16(fx_rsqrt_node + i + 1);
  return static_cast<uint16_t>(a - hi16u(mul_uu(static_cast<uint16_t>(a - b), t) + 0x8000u));
}

// Brings n > 0 into [2^30, 2^32) by shifting left 2 bits at a time; returns the count.
uint8_t normalize_even(uint32_t* n) {
  uint8_t k = 0;
  while (*n < (1ul << 22)) {
    *n <<= 8;
    k = static_cast<uint8_t>(k + 4);
  }
  while (*n < (1ul << 30)) {
    *n = shl2(*n);
    ++k;
  }
  return k;
}

FX_INLINE uint16_t round_hi16(uint32_t n) {
  return n >= 0xFFFF8000u ? static_cast<uint16_t>(0xFFFFu) : hi16u(n + 0x8000u);
}

}  // namespace

#if defined(__AVR__)
// acc += a b (signed 16 x 16 into a 32-bit accumulator); z is a register holding 0 (r1 is
// busy with the product). For mulsu the carry is the product's sign, so "sbc top, z"
// extends it before the add.
#define FX_MAC_ASM(A, B)                                   \
  "muls  %B" A ", %B" B "\n\t"                             \
  "add   %C0, r0\n\t"                                      \
  "adc   %D0, r1\n\t"                                      \
  "mul   %A" A ", %A" B "\n\t"                             \
  "add   %A0, r0\n\t"                                      \
  "adc   %B0, r1\n\t"                                      \
  "adc   %C0, %1\n\t"                                      \
  "adc   %D0, %1\n\t"                                      \
  "mulsu %B" A ", %A" B "\n\t"                             \
  "sbc   %D0, %1\n\t"                                      \
  "add   %B0, r0\n\t"                                      \
  "adc   %C0, r1\n\t"                                      \
  "adc   %D0, %1\n\t"                                      \
  "mulsu %B" B ", %A" A "\n\t"                             \
  "sbc   %D0, %1\n\t"                                      \
  "add   %B0, r0\n\t"                                      \
  "adc   %C0, r1\n\t"                                      \
  "adc   %D0, %1\n\t"
// acc -= a b
#define FX_MSC_ASM(A, B)                                   \
  "muls  %B" A ", %B" B "\n\t"                             \
  "sub   %C0, r0\n\t"                                      \
  "sbc   %D0, r1\n\t"                                      \
  "mul   %A" A ", %A" B "\n\t"                             \
  "sub   %A0, r0\n\t"                                      \
  "sbc   %B0, r1\n\t"                                      \
  "sbc   %C0, %1\n\t"                                      \
  "sbc   %D0, %1\n\t"                                      \
  "mulsu %B" A ", %A" B "\n\t"                             \
  "adc   %D0, %1\n\t"                                      \
  "sub   %B0, r0\n\t"                                      \
  "sbc   %C0, r1\n\t"                                      \
  "sbc   %D0, %1\n\t"                                      \
  "mulsu %B" B ", %A" A "\n\t"                             \
  "adc   %D0, %1\n\t"                                      \
  "sub   %B0, r0\n\t"                                      \
  "sbc   %C0, r1\n\t"                                      \
  "sbc   %D0, %1\n\t"
#endif

__attribute__((noinline)) int32_t mac2(int16_t a, int16_t b, int16_t c, int16_t d) {
#if defined(__AVR__)
  int32_t acc;
  uint8_t z;
  __asm__("clr   %1\n\t"
          "clr   %A0\n\t"
          "clr   %B0\n\t"
          "movw  %C0, %A0\n\t"
          FX_MAC_ASM("2", "3") FX_MAC_ASM("4", "5")
          "clr   __zero_reg__"
          : "=&r"(acc), "=&r"(z)
          : "a"(a), "a"(b), "a"(c), "a"(d));
  return acc;
#else
  return static_cast<int32_t>(a) * b + static_cast<int32_t>(c) * d;
#endif
}

__attribute__((noinline)) int32_t msc2(int16_t a, int16_t b, int16_t c, int16_t d) {
#if defined(__AVR__)
  int32_t acc;
  uint8_t z;
  __asm__("clr   %1\n\t"
          "clr   %A0\n\t"
          "clr   %B0\n\t"
          "movw  %C0, %A0\n\t"
          FX_MAC_ASM("2", "3") FX_MSC_ASM("4", "5")
          "clr   __zero_reg__"
          : "=&r"(acc), "=&r"(z)
          : "a"(a), "a"(b), "a"(c), "a"(d));
  return acc;
#else
  return static_cast<int32_t>(a) * b - static_cast<int32_t>(c) * d;
#endif
}

__attribute__((noinline)) int32_t dot_n(const int16_t* u, const int16_t* v, uint8_t n) {
#if defined(__AVR__)
  int32_t acc;
  uint8_t z;
  int16_t a, b;
  __asm__ volatile(
      "clr   %1\n\t"
      "clr   %A0\n\t"
      "clr   %B0\n\t"
      "movw  %C0, %A0\n"
      "1:\n\t"
      "ld    %A2, X+\n\t"
      "ld    %B2, X+\n\t"
      "ld    %A3, Z+\n\t"
      "ld    %B3, Z+\n\t"
      FX_MAC_ASM("2", "3")
      "dec   %4\n\t"
      "brne  1b\n\t"
      "clr   __zero_reg__"
      : "=&r"(acc), "=&r"(z), "=&a"(a), "=&a"(b), "+r"(n), "+x"(u), "+z"(v)
      :
      : "memory");
  return acc;
#else
  int32_t acc = 0;
  for (uint8_t i = 0; i < n; ++i) acc += static_cast<int32_t>(u[i]) * v[i];
  return acc;
#endif
}

__attribute__((noinline)) uint32_t sumsq3(const int16_t* v) {
#if defined(__AVR__)
  return static_cast<uint32_t>(dot3(v, v));  // the accumulator wraps mod 2^32: exact
#else
  return static_cast<uint32_t>(static_cast<int32_t>(v[0]) * v[0]) +
         static_cast<uint32_t>(static_cast<int32_t>(v[1]) * v[1]) +
         static_cast<uint32_t>(static_cast<int32_t>(v[2]) * v[2]);
#endif
}

uint16_t rsqrt_q15(uint32_t n, uint8_t* k) {
  if (n == 0) {
    *k = 0;
    return 0;
  }
  *k = normalize_even(&n);
  return rsqrt_core_q15(round_hi16(n));
}

uint16_t sqrt_q30_to_q15(uint32_t n) {
  if (n == 0) return 0;
  uint8_t k = normalize_even(&n);
  uint16_t x16 = round_hi16(n);
  uint32_t r = mul_uu(x16, rsqrt_core_q15(x16));  // sqrt(x), Q31
  // sqrt(n) = sqrt(x) 2^(16 - k): Q31 -> >> (15 + k), rounded.
  uint32_t s = (shr_var(r, static_cast<uint8_t>(14 + k)) + 1) >> 1;
  return s > 0xFFFFu ? static_cast<uint16_t>(0xFFFFu) : static_cast<uint16_t>(s);
}

}  // namespace fx
