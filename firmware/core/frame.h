// Frame builder for the binary stream (docs/protocol.md):
//   wire = COBS(payload || crc16_le) || 0x00,  payload = id:u8 seq:u16 t_us:u32 body...
// Portable: the firmware and the host twin build frames with the same code.
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace fx {

enum MsgId : uint8_t {
  kMsgRaw = 0x01,
  kMsgAttitude = 0x02,
  kMsgStatus = 0x03,
  kMsgConfig = 0x04,
  kMsgReply = 0x05,
  kMsgText = 0x7F,
};

constexpr size_t kMaxPayload = 96;                   // header + body, without the CRC
constexpr size_t kHeaderBytes = 7;                   // id, seq, t_us
constexpr size_t kMaxBody = kMaxPayload - kHeaderBytes;
// COBS adds one byte per 254 and the delimiter one more.
constexpr size_t kMaxWire = kMaxPayload + 2 + 1 + 1;

// Accumulates one message's payload; little-endian field writers.
class FrameBuilder {
 public:
  void begin(MsgId id, uint16_t seq, uint32_t t_us);
  void u8(uint8_t v);
  void u16(uint16_t v);
  void u32(uint32_t v);
  void i16(int16_t v) { u16(static_cast<uint16_t>(v)); }
  void i32(int32_t v) { u32(static_cast<uint32_t>(v)); }
  // n values, little-endian, with one bounds check
  void i16s(const int16_t* v, uint8_t n);
  void i32s(const int32_t* v, uint8_t n);
  void bytes(const uint8_t* p, size_t n);
  // Appends the CRC, COBS-encodes into `wire` (kMaxWire bytes) and terminates with 0x00.
  // Returns the wire length. The builder must be begun again afterwards.
  size_t finish(uint8_t* wire);
  size_t payload_len() const { return len_; }

 private:
  uint8_t buf_[kMaxPayload + 2];
  size_t len_ = 0;
};

// COBS-encodes src into dst (which must hold n + n/254 + 1 bytes); returns the encoded
// length, without a delimiter.
size_t cobs_encode(const uint8_t* src, size_t n, uint8_t* dst);

}  // namespace fx
