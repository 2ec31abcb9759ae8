#include "frame.h"

#include "crc16.h"

namespace fx {

void FrameBuilder::begin(MsgId id, uint16_t seq, uint32_t t_us) {
  len_ = 0;
  u8(id);
  u16(seq);
  u32(t_us);
}

void FrameBuilder::u8(uint8_t v) {
  if (len_ < kMaxPayload) buf_[len_++] = v;  // over-long bodies are cut, never overflow
}

void FrameBuilder::u16(uint16_t v) {
  u8(static_cast<uint8_t>(v));
  u8(static_cast<uint8_t>(v >> 8));
}

void FrameBuilder::u32(uint32_t v) {
  if (len_ + 4 > kMaxPayload) {  // the cut falls inside: byte by byte, as u8 cuts
    u16(static_cast<uint16_t>(v));
    u16(static_cast<uint16_t>(v >> 16));
    return;
  }
  uint8_t* p = buf_ + len_;  // one bounds check for the four bytes
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
  p[2] = static_cast<uint8_t>(v >> 16);
  p[3] = static_cast<uint8_t>(v >> 24);
  len_ += 4;
}

void FrameBuilder::i16s(const int16_t* v, uint8_t n) {
  if (len_ + 2u * n > kMaxPayload) {  // cut: value by value, as u16 cuts
    for (uint8_t i = 0; i < n; ++i) u16(static_cast<uint16_t>(v[i]));
    return;
  }
  uint8_t* p = buf_ + len_;
  for (uint8_t i = 0; i < n; ++i, p += 2) {
    const uint16_t x = static_cast<uint16_t>(v[i]);
    p[0] = static_cast<uint8_t>(x);
    p[1] = static_cast<uint8_t>(x >> 8);
  }
  len_ += 2u * n;
}

void FrameBuilder::i32s(const int32_t* v, uint8_t n) {
  if (len_ + 4u * n > kMaxPayload) {  // cut: value by value, as u32 cuts
    for (uint8_t i = 0; i < n; ++i) u32(static_cast<uint32_t>(v[i]));
    return;
  }
  uint8_t* p = buf_ + len_;  // one bounds check for them all
  for (uint8_t i = 0; i < n; ++i, p += 4) {
    const uint32_t x = static_cast<uint32_t>(v[i]);
    p[0] = static_cast<uint8_t>(x);
    p[1] = static_cast<uint8_t>(x >> 8);
    p[2] = static_cast<uint8_t>(x >> 16);
    p[3] = static_cast<uint8_t>(x >> 24);
  }
  len_ += 4u * n;
}

void FrameBuilder::bytes(const uint8_t* p, size_t n) {
  for (size_t i = 0; i < n; ++i) u8(p[i]);
}

size_t FrameBuilder::finish(uint8_t* wire) {
  // buf_ has two bytes beyond kMaxPayload for the CRC: no copy on the Uno's small stack.
  const uint16_t crc = crc16_ccitt(buf_, len_);
  buf_[len_] = static_cast<uint8_t>(crc);
  buf_[len_ + 1] = static_cast<uint8_t>(crc >> 8);
  const size_t n = cobs_encode(buf_, len_ + 2, wire);
  wire[n] = 0x00;
  return n + 1;
}

size_t cobs_encode(const uint8_t* src, size_t n, uint8_t* dst) {
  // Each block starts with a code byte: the distance to the next zero (or 0xFF for a full
  // 254-byte block without one). Cheshire & Baker, IEEE/ACM ToN 7(2), 1999. Pointers, not
  // indices: on the AVR each indexed store would cost an address computation.
  uint8_t* code_at = dst;
  uint8_t* out = dst + 1;
  uint8_t code = 1;
  for (const uint8_t* end = src + n; src != end; ++src) {
    const uint8_t b = *src;
    if (b != 0) {
      *out++ = b;
      if (++code != 0xFF) continue;
    }
    *code_at = code;  // a zero, or a full block: close it
    code_at = out++;
    code = 1;
  }
  *code_at = code;
  return static_cast<size_t>(out - dst);
}

}  // namespace fx
