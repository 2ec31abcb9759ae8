// Fixed-point primitives of the filter core: exact 16 x 16 multiplies, cheap shifts,
// reciprocal square root, square root (fx_math.cpp), atan2 and asin (fx_atan.cpp).
// Portable C++11; on AVR the three multiplies are inline assembly (MUL/MULS/MULSU, 19
// cycles instead of a ~44-cycle libgcc call) and give bit-identical results to the
// portable fallback because both are exact.
//
// Q formats (the suffix names the number of fractional bits):
//   _q15  int16  [-1, 1)        unit vectors, the quaternion's working copy, R entries;
//                               +1.0 saturates to 32767 (an error of 3e-5)
//   _q14  int16  [-2, 2)        differences of unit vectors
//   _q16  uint16 [0, 1)         ratios, squared ratios (atan2's t and u)
//   _q30  int32  [-2, 2)        products of two _q15 numbers, the quaternion state (Q2.30)
//   deg_q16 int32 [-32768, 32768) degrees, the ATTITUDE wire format (docs/protocol.md)
//
// Shifts: avr-gcc -Os turns an int32 shift by anything but 1, 8, 16 or 24 into a loop of
// 7 cycles per bit, so the fixed shifts here are built from those (FX_BARRIER keeps the
// compiler from folding a >>8 and a >>1 back into one looped >>9); variable ones go by
// whole bytes, then bits.
#pragma once
#include <stdint.h>

namespace fx {

// The primitives below are a few instructions each; at -Os avr-gcc would otherwise call
// them out of line and pay more in call overhead and register moves than in arithmetic.
#define FX_INLINE inline __attribute__((always_inline))

// The 16 x 16 multiplies: out of line on the ATmega328P, whose 32 KB the application
// fills, inline elsewhere (the Mega, the host). Same instructions either way: the results
// are identical, only the call overhead differs.
#if defined(__AVR_ATmega328P__)
#define FX_MUL __attribute__((noinline)) inline
#else
#define FX_MUL FX_INLINE
#endif

#if defined(__AVR__)
// An empty asm that claims to change x: the compiler must materialise the value here.
#define FX_BARRIER(x) __asm__("" : "+r"(x))
#else
#define FX_BARRIER(x) ((void)0)
#endif

// --- exact multiplies ------------------------------------------------------------------

// r1 (__zero_reg__) holds the high byte of each product, so the carries go through z, a
// register cleared first; r1 is cleared again at the end, as avr-gcc expects.
FX_MUL int32_t mul_ss(int16_t a, int16_t b) {
#if defined(__AVR__)
  int32_t r;
  uint8_t z;
  __asm__(
      "clr   %1\n\t"
      "muls  %B2, %B3\n\t"
      "movw  %C0, r0\n\t"
      "mul   %A2, %A3\n\t"
      "movw  %A0, r0\n\t"
      "mulsu %B2, %A3\n\t"
      "sbc   %D0, %1\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "mulsu %B3, %A2\n\t"
      "sbc   %D0, %1\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "clr   __zero_reg__"
      : "=&r"(r), "=&r"(z)
      : "a"(a), "a"(b));
  return r;
#else
  return static_cast<int32_t>(a) * b;
#endif
}

FX_MUL int32_t mul_su(int16_t a, uint16_t b) {
#if defined(__AVR__)
  int32_t r;
  uint8_t z;
  __asm__(
      "clr   %1\n\t"
      "mulsu %B2, %B3\n\t"
      "movw  %C0, r0\n\t"
      "mul   %A2, %A3\n\t"
      "movw  %A0, r0\n\t"
      "mulsu %B2, %A3\n\t"
      "sbc   %D0, %1\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "mul   %A2, %B3\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "clr   __zero_reg__"
      : "=&r"(r), "=&r"(z)
      : "a"(a), "a"(b));
  return r;
#else
  return static_cast<int32_t>(a) * static_cast<int32_t>(b);
#endif
}

FX_MUL uint32_t mul_uu(uint16_t a, uint16_t b) {
#if defined(__AVR__)
  uint32_t r;
  uint8_t z;
  __asm__(
      "clr   %1\n\t"
      "mul   %B2, %B3\n\t"
      "movw  %C0, r0\n\t"
      "mul   %A2, %A3\n\t"
      "movw  %A0, r0\n\t"
      "mul   %B2, %A3\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "mul   %A2, %B3\n\t"
      "add   %B0, r0\n\t"
      "adc   %C0, r1\n\t"
      "adc   %D0, %1\n\t"
      "clr   __zero_reg__"
      : "=&r"(r), "=&r"(z)
      : "r"(a), "r"(b));
  return r;
#else
  return static_cast<uint32_t>(a) * b;
#endif
}

// --- constants in flash ----------------------------------------------------------------
// On AVR a const table would be copied to RAM at start-up; FX_ROM keeps it in flash (the
// .progmem.data section, placed at the start of flash, so LPM reaches it on the Mega too)
// and rom_u16 reads it with LPM. On the host both are plain.
#if defined(__AVR__)
#define FX_ROM __attribute__((section(".progmem.data")))
FX_INLINE uint16_t rom_u16(const uint16_t* p) {
  uint16_t v;
  __asm__("lpm %A0, Z+\n\t"
          "lpm %B0, Z"
          : "=r"(v), "+z"(p));
  return v;
}
#else
#define FX_ROM
FX_INLINE uint16_t rom_u16(const uint16_t* p) { return *p; }
#endif

// --- cheap shifts ----------------------------------------------------------------------

FX_INLINE int16_t hi16(int32_t x) { return static_cast<int16_t>(x >> 16); }
FX_INLINE uint16_t hi16u(uint32_t x) { return static_cast<uint16_t>(x >> 16); }

// floor(x / 2^15): the high word doubled plus bit 15.
FX_INLINE int32_t shr15(int32_t x) {
  int32_t h = x >> 16;
  FX_BARRIER(h);
  return h * 2 + (static_cast<uint16_t>(x) >> 15);
}

// Saturating int32 -> int16.
int16_t sat16(int32_t x);

// Saturating negation: -(-32768) is 32767.
FX_INLINE int16_t neg_sat16(int16_t x) {
  return x == -32768 ? static_cast<int16_t>(32767) : static_cast<int16_t>(-x);
}

// _q30 -> _q15, rounded half up, saturated to [-32768, 32767].
int16_t q30_to_q15(int32_t x);

// (a * b) >> 16, floored; a signed 16, b unsigned 32: a * Bh + (a * Bl) >> 16.
int32_t mulhi_s16_u32(int16_t a, uint32_t b);

// (a * b) >> 16, rounded half up; a signed 16, b unsigned 32. For quantities summed every
// sample, where a floor would add a bias of half an LSB per sample.
int32_t mulhi_round_s16_u32(int16_t a, uint32_t b);

// (a * b) >> 16, floored; a signed 32, b signed 16.
int32_t mulhi_s32_s16(int32_t a, int16_t b);

// (a * b) >> 16, floored; both unsigned, a 32 bit, b 16 bit.
uint32_t mulhi_u32_u16(uint32_t a, uint16_t b);

// (a * b) >> 16, floored; a signed 32, b unsigned 16.
int32_t mulhi_s32_u16(int32_t a, uint16_t b);

// --- multiply-accumulate kernels (fx_math.cpp) ---------------------------------------------
// Out of line on purpose: a call site is 10-16 bytes where an inlined product is 40, and
// the AVR bodies accumulate straight into the result registers (22 cycles per product).
// All results are exact; the caller guarantees |result| < 2^31.

int32_t mac2(int16_t a, int16_t b, int16_t c, int16_t d);  // a b + c d
int32_t msc2(int16_t a, int16_t b, int16_t c, int16_t d);  // a b - c d
int32_t dot_n(const int16_t* u, const int16_t* v, uint8_t n);  // u . v, n >= 1 components
inline int32_t dot3(const int16_t* u, const int16_t* v) { return dot_n(u, v, 3); }
inline int32_t dot4(const int16_t* u, const int16_t* v) { return dot_n(u, v, 4); }
uint32_t sumsq3(const int16_t* v);                         // |v|^2 (< 2^32 for any int16)

// --- functions (fx_math.cpp) -------------------------------------------------------------

// Reciprocal square root: for n > 0 returns y (uint16, Q15 mantissa in [0.5, 2)) and k so
// that 1 / sqrt(n) = y * 2^(k - 31), i.e. y = 2^(31 - k) / sqrt(n). k = 0 for n in
// [2^30, 2^32), k = 1 for [2^28, 2^30), and so on. Relative error < 1e-4. n = 0 gives
// y = 0, k = 0.
uint16_t rsqrt_q15(uint32_t n, uint8_t* k);

// Square root of a _q30 number in [0, 2^32) as _q15, i.e. floor-ish(sqrt(n)); rel. err < 1e-4.
uint16_t sqrt_q30_to_q15(uint32_t n);



// --- functions (fx_atan.cpp) -------------------------------------------------------------

// atan2(y, x) in degrees Q16.16, in (-180, 180]; any int32 inputs (a common scale does not
// matter); atan2(0, 0) = 0. Error < 0.0012 deg. With n, also the length of (x, y) up to a
// common factor, from the ratio atan2 computes anyway: |(x, y)| = n->max n->g sqrt(2) / 65535,
// n->max = max(|x|, |y|), n->g = 65535 sqrt((1 + t^2)/2) ([46340, 65535], relative error
// < 3e-5; t = min/max, 0 for (0, 0)).
struct Atan2Norm {
  uint32_t max;
  uint16_t g;
};
int32_t atan2_deg_q16(int32_t y, int32_t x, Atan2Norm* n = 0);

// asin(s) in degrees Q16.16 for s in _q15 ([-1, 1]), as atan2(s, sqrt(1 - s^2)): error
// < 0.003 deg (near |s| = 1 the Q15 input itself is coarse: one step moves the angle by
// up to 0.45 deg there).
int32_t asin_deg_q16(int16_t s_q15);

// --- more functions (fx_math.cpp) ----------------------------------------------------------

// x >> n (floor) for any n < 32, whole bytes first.
int32_t shr_n(int32_t x, uint8_t n);

// Block floating point: n <= 4 int32 as int16 out = round(in 2^-e), the largest magnitude
// in [2^14, 2^15) (saturated at 32767); returns e, or kNoExponent (and writes nothing) when
// all are zero.
const int8_t kNoExponent = -128;
int8_t normalize_n(const int32_t* in, uint8_t n, int16_t* out);

}  // namespace fx
