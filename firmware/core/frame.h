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
// COBS adds one code byte (the payload and its CRC stay below 254 bytes, one block) and the
// delimiter one more.
constexpr size_t kMaxWire = kMaxPayload + 2 + 1 + 1;
static_assert(kMaxPayload + 2 < 254, "one COBS block: no 0xFF codes");

// Accumulates one message's payload; little-endian field writers. The frame is built in
// place: the payload sits one byte in, where COBS puts its first code byte, and finish()
// encodes it where it lies (no second buffer on the Uno's small stack).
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
  // Appends the CRC, COBS-encodes in place and terminates with 0x00; the frame is then
  // wire()[0 .. the returned length). The builder must be begun again afterwards.
  size_t finish();
  const uint8_t* wire() const { return buf_; }
  // The payload as written so far (the AVR queues it with hal::uart_write_frame, which
  // does finish()'s steps on the way into the transmit ring).
  const uint8_t* payload() const { return buf_ + kPayloadAt; }
  size_t payload_len() const { return end_ - kPayloadAt; }

 private:
  static constexpr size_t kPayloadAt = 1;  // buf_[0]: COBS's first code byte
  // (end_ first: an AVR reaches it from `this` with a two-byte ldd/std)
  uint8_t end_ = kPayloadAt;  // one past the payload's last byte (kMaxWire < 256)
  uint8_t buf_[kMaxWire];
};

}  // namespace fx
