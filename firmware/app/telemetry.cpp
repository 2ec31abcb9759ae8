#include "telemetry.h"

#include "hal/avr/board.h"
#include "hal/avr/uart.h"
#include "text.h"

namespace fx {

constexpr uint8_t kFwMajor = 0;
constexpr uint8_t kFwMinor = 1;

// Out of line: inlined, each of the six messages carried its own copy of the header (the
// Uno's image was 328 B larger).
__attribute__((noinline)) FrameBuilder& Telemetry::begin(MsgId id, uint32_t t_us) {
  fb_.begin(id, seq_++, t_us);
  return fb_;
}

// FrameBuilder::finish()'s CRC and COBS, done by the UART on the way into its ring (one walk
// of the payload instead of three).
__attribute__((noinline)) void Telemetry::send() {
  if (!hal::uart_write_frame(fb_.payload(), static_cast<uint8_t>(fb_.payload_len()))) ++tx_dropped_;
}

void Telemetry::line(Text& t) {
  t.newline();
  if (!hal::uart_write(t.data(), t.size())) ++tx_dropped_;
}

void Telemetry::text_sample(const int32_t* ypr_deg_q16, const Mpu9250Sample* s,
                            const Ak8963Sample& m) {
  Text t;
  if (ypr_deg_q16) {
    // deg Q16.16 -> 0.01 deg, rounded
    int32_t c[3];
    for (uint8_t i = 0; i < 3; ++i) {
      const int32_t v = ypr_deg_q16[i];
      c[i] = (v * 100 + (v >= 0 ? 32768 : -32768)) / 65536;  // |v| <= 180 << 16: fits
    }
    t.str_P(PSTR("yaw:")).centi(c[0]).str_P(PSTR(",pitch:")).centi(c[1]);
    t.str_P(PSTR(",roll:")).centi(c[2]);
  }
  if (s) {
    static const char kNames[] PROGMEM = "ax\0ay\0az\0gx\0gy\0gz\0mx\0my\0mz";
    for (uint8_t i = 0; i < 9; ++i) {
      const int16_t v = i < 3 ? s->accel[i] : i < 6 ? s->gyro[i - 3] : m.field[i - 6];
      if (i || ypr_deg_q16) t.chr(',');
      t.str_P(kNames + 3 * i).chr(':').dec(v);
    }
  }
  if (t.size()) line(t);
}

void Telemetry::attitude(uint32_t t_us, const int32_t q_q30[4], const int32_t ypr_deg_q16[3],
                         uint8_t flags) {
  FrameBuilder& f = begin(kMsgAttitude, t_us);
  f.i32s(q_q30, 4);
  f.i32s(ypr_deg_q16, 3);
  f.u8(flags);
  send();
}

void Telemetry::raw(uint32_t t_us, const Mpu9250Sample& s, const Ak8963Sample& m,
                    uint8_t mag_flags) {
  FrameBuilder& f = begin(kMsgRaw, t_us);
  f.i16s(s.accel, 3);
  f.i16s(s.gyro, 3);
  if (mag_flags & kMagAbsent) {
    for (uint8_t i = 0; i < 3; ++i) f.u16(0);
  } else {
    f.i16s(m.field, 3);
  }
  f.i16(s.temp);
  f.u8(mag_flags);
  send();
}

__attribute__((noinline)) void Telemetry::status(uint32_t t_us, const StatusReport& r) {
  if (text_mode_) {
    Text t;
    t.str_P(PSTR("status:")).hex(static_cast<uint8_t>(r.flags >> 8));
    t.str_P(PSTR(",flags_lo:")).hex(static_cast<uint8_t>(r.flags));
    t.str_P(PSTR(",fault:")).dec(r.fault).str_P(PSTR(",dropped:")).dec(r.dropped);
    line(t);
    return;
  }
  begin(kMsgStatus, t_us).bytes(reinterpret_cast<const uint8_t*>(&r), sizeof(r));
  send();
}

__attribute__((noinline)) void Telemetry::config(uint32_t t_us, ConfigReport& r) {
  if (text_mode_) {
    Text t;
    t.str_P(PSTR("# whoami ")).hex(r.whoami).str_P(PSTR(" rate ")).dec(r.rate_hz);
    line(t);
    return;
  }
  r.fw_major = kFwMajor;
  r.fw_minor = kFwMinor;
  r.board_id = FX_BOARD_ID;
  begin(kMsgConfig, t_us).bytes(reinterpret_cast<const uint8_t*>(&r), sizeof(r));
  send();
}

void Telemetry::text(uint32_t t_us, const uint8_t* s, uint8_t n) {
  if (text_mode_) {
    Text t;
    t.str_P(PSTR("# ")).bytes(s, n);
    line(t);
    return;
  }
  FrameBuilder& f = begin(kMsgText, t_us);
  f.bytes(s, n);
  send();
}

}  // namespace fx

namespace fx {

void Telemetry::reply(uint32_t t_us, bool ok, const uint8_t* s, uint8_t n) {
  if (text_mode_) {
    Text t;
    line(t.bytes(s, n));
    return;
  }
  FrameBuilder& f = begin(kMsgReply, t_us);
  f.u8(ok ? 1 : 0);
  f.bytes(s, n);
  send();
}

}  // namespace fx
