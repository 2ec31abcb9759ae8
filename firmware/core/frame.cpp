#include "frame.h"

#include "crc16.h"

namespace fx {

void FrameBuilder::begin(MsgId id, uint16_t seq, uint32_t t_us) {
  end_ = kPayloadAt;
  u8(id);
  u16(seq);
  u32(t_us);
}

void FrameBuilder::u8(uint8_t v) {
  // over-long bodies are cut, never overflow
  if (end_ < static_cast<uint8_t>(kPayloadAt + kMaxPayload)) buf_[end_++] = v;
}

void FrameBuilder::u16(uint16_t v) {
  u8(static_cast<uint8_t>(v));
  u8(static_cast<uint8_t>(v >> 8));
}

void FrameBuilder::u32(uint32_t v) {
  if (end_ + 4u > kPayloadAt + kMaxPayload) {  // the cut falls inside: byte by byte, as u8 cuts
    u16(static_cast<uint16_t>(v));
    u16(static_cast<uint16_t>(v >> 16));
    return;
  }
  uint8_t* p = buf_ + end_;  // one bounds check for the four bytes
  p[0] = static_cast<uint8_t>(v);
  p[1] = static_cast<uint8_t>(v >> 8);
  p[2] = static_cast<uint8_t>(v >> 16);
  p[3] = static_cast<uint8_t>(v >> 24);
  end_ = static_cast<uint8_t>(end_ + 4);
}

void FrameBuilder::i16s(const int16_t* v, uint8_t n) {
  if (end_ + 2u * n > kPayloadAt + kMaxPayload) {  // cut: value by value, as u16 cuts
    for (uint8_t i = 0; i < n; ++i) u16(static_cast<uint16_t>(v[i]));
    return;
  }
  uint8_t* p = buf_ + end_;
  for (uint8_t i = 0; i < n; ++i, p += 2) {
    const uint16_t x = static_cast<uint16_t>(v[i]);
    p[0] = static_cast<uint8_t>(x);
    p[1] = static_cast<uint8_t>(x >> 8);
  }
  end_ = static_cast<uint8_t>(end_ + 2u * n);
}

void FrameBuilder::i32s(const int32_t* v, uint8_t n) {
  if (end_ + 4u * n > kPayloadAt + kMaxPayload) {  // cut: value by value, as u32 cuts
    for (uint8_t i = 0; i < n; ++i) u32(static_cast<uint32_t>(v[i]));
    return;
  }
  uint8_t* p = buf_ + end_;  // one bounds check for them all
  for (uint8_t i = 0; i < n; ++i, p += 4) {
    const uint32_t x = static_cast<uint32_t>(v[i]);
    p[0] = static_cast<uint8_t>(x);
    p[1] = static_cast<uint8_t>(x >> 8);
    p[2] = static_cast<uint8_t>(x >> 16);
    p[3] = static_cast<uint8_t>(x >> 24);
  }
  end_ = static_cast<uint8_t>(end_ + 4u * n);
}

void FrameBuilder::bytes(const uint8_t* p, size_t n) {
  for (size_t i = 0; i < n; ++i) u8(p[i]);
}

size_t FrameBuilder::finish() {
  const uint16_t crc = crc16_ccitt(buf_ + kPayloadAt, end_ - kPayloadAt);
  uint8_t* end = buf_ + end_;
  end[0] = static_cast<uint8_t>(crc);
  end[1] = static_cast<uint8_t>(crc >> 8);
  end += 2;
  // COBS (Cheshire & Baker, IEEE/ACM ToN 7(2), 1999) in place: each zero becomes the
  // distance to the next one, buf_[0] the distance to the first, the last code points at
  // the delimiter. One block (kMaxPayload + 2 < 254), so no 0xFF codes.
  uint8_t* code_at = buf_;
  uint8_t code = 1;
  uint8_t* p = buf_ + kPayloadAt;
  uint8_t n = static_cast<uint8_t>(end - p);  // >= 9: the header and the CRC
  do {  // (a byte count, not a pointer compare: 10 cycles a byte on the AVR, not 16)
    if (*p == 0) {
      *code_at = code;
      code_at = p;
      code = 0;
    }
    ++p;
    ++code;
  } while (--n);
  *code_at = code;
  *end = 0x00;
  return static_cast<size_t>(end + 1 - buf_);
}

}  // namespace fx
