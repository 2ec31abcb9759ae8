#include "crc16.h"

namespace fx {

namespace {

// One byte into the register hi:lo. The shift-register form of the 0x1021 polynomial, one
// byte at a time: the eight bit steps collapse into
//   crc' = (crc << 8) ^ (x << 12) ^ (x << 5) ^ x,  x = (crc >> 8) ^ byte, x ^= x >> 4
// (the classic byte-wise reduction of x^16 + x^12 + x^5 + 1), written on the two bytes so
// that an 8-bit CPU never shifts a 16-bit value (avr-gcc would loop bit by bit).
inline void step(uint8_t* hi, uint8_t* lo, uint8_t byte) {
  uint8_t x = static_cast<uint8_t>(*hi ^ byte);
  x = static_cast<uint8_t>(x ^ (x >> 4));
  *hi = static_cast<uint8_t>(*lo ^ static_cast<uint8_t>(x << 4) ^ (x >> 3));
  *lo = static_cast<uint8_t>(static_cast<uint8_t>(x << 5) ^ x);
}

}  // namespace

uint16_t crc16_update(uint16_t crc, uint8_t byte) {
  uint8_t hi = static_cast<uint8_t>(crc >> 8), lo = static_cast<uint8_t>(crc);
  step(&hi, &lo, byte);
  return static_cast<uint16_t>((hi << 8) | lo);
}

uint16_t crc16_ccitt(const uint8_t* data, size_t len, uint16_t crc) {
  uint8_t hi = static_cast<uint8_t>(crc >> 8), lo = static_cast<uint8_t>(crc);
  for (size_t i = 0; i < len; ++i) step(&hi, &lo, data[i]);
  return static_cast<uint16_t>((hi << 8) | lo);
}

}  // namespace fx
