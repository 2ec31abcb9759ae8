// The AVR half of the bit-exact check: runs the filter core on input vectors received over
// USART0 and sends every output back, so a host test can compare >= 10,000 samples
// (including extreme and saturating inputs) with host/fixahrs/twin.py. Polled, 1 Mbaud 8N1
// (U2X, UBRR 1 at 16 MHz), no interrupts; the emulator paces --uart-in at that rate.
//
// Stream format (all little-endian):
//   board -> host, at start:  'B'                                    ready
//   host -> board:  'C' u8 gyro_fs u8 accel_fs u16 beta_q16 u16 zeta_q24
//                       u16 accel_rejection_mg i32 declination_deg_q16    (13 bytes)
//                   resets the filter with these settings; the board answers 'K'
//   host -> board:  'S' i16 gyro[3] i16 accel[3] i16 mag[3] u8 mag_valid u32 dt_us
//                                                                          (24 bytes)
//                   one update; the board answers
//   board -> host:  'R' i32 q_q30[4] i32 ypr_deg_q16[3] u8 flags i32 gyro_bias_q16[3]
//                                                                          (42 bytes)
//   host -> board:  'M' u8 op, operands       one core function, answered 'M' result:
//       op 1 rsqrt_q15      u32 n               -> u16 y, u8 k
//       op 2 sqrt_q30_to_q15 u32 n              -> u16
//       op 3 atan2_deg_q16  i32 y, i32 x        -> i32
//       op 4 asin_deg_q16   i16 s               -> i32
//       op 5 angles         i32 q_q30[4], i32 declination_deg_q16 -> i32 ypr[3]
//       op 6 mul_ss / 7 mul_su / 8 mul_uu   16-bit a, b -> 32-bit product
//       op 9 ak8963_to_chip + chip_to_body + ak8963_adjust: i16 h[3], u8 asa[3]
//                                            -> i16 chip[3], i16 body[3], i16 adjusted[3]
//       op 10 calibration_apply, one twin.CAL_RECORD -> i16 accel[3], gyro[3], mag[3]
//       op 11 calibration_apply_body on the record's accel and gyro sent big-endian, as the
//             MPU-9250 does                 -> i16 accel[3], gyro[3] (body axes)
//   host -> board:  'E'   end: the board answers 'E' and sleeps (the emulator stops)
// Any other byte is answered with '?' and ignored. Build: make -C firmware/bench.
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "core/ahrs_fx.h"
#include "core/calibration.h"
#include "core/axes.h"
#include "core/fx_math.h"

namespace {

void uart_init() {
  UCSR0A = _BV(U2X0);
  UBRR0H = 0;
  UBRR0L = 1;  // 16 MHz / (8 * (1 + 1)) = 1 Mbaud
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
  UCSR0B = _BV(RXEN0) | _BV(TXEN0);
}

uint8_t rx() {
  while (!(UCSR0A & _BV(RXC0))) {
  }
  return UDR0;
}

void tx(uint8_t b) {
  while (!(UCSR0A & _BV(UDRE0))) {
  }
  UDR0 = b;
}

uint16_t rx16() {
  uint16_t lo = rx();
  return static_cast<uint16_t>(lo | (static_cast<uint16_t>(rx()) << 8));
}

uint32_t rx32() {
  uint32_t lo = rx16();
  return lo | (static_cast<uint32_t>(rx16()) << 16);
}

void tx16(uint16_t v) {
  tx(static_cast<uint8_t>(v));
  tx(static_cast<uint8_t>(v >> 8));
}

void tx32(int32_t v) {
  uint32_t u = static_cast<uint32_t>(v);
  for (uint8_t i = 0; i < 4; ++i) {
    tx(static_cast<uint8_t>(u));
    u >>= 8;
  }
}

}  // namespace

int main() {
  uart_init();
  fx::AhrsFxSettings cfg;
  fx::ahrs_fx_default_settings(&cfg);
  fx::AhrsFx f;
  fx::ahrs_fx_init(&f, &cfg);
  tx('B');
  for (;;) {
    uint8_t c = rx();
    if (c == 'C') {
      cfg.gyro_fs = rx();
      cfg.accel_fs = rx();
      cfg.beta_q16 = rx16();
      cfg.zeta_q24 = rx16();
      cfg.accel_rejection_mg = rx16();
      cfg.declination_deg_q16 = static_cast<int32_t>(rx32());
      fx::ahrs_fx_init(&f, &cfg);
      tx('K');
    } else if (c == 'S') {
      fx::ImuRaw raw;
      for (uint8_t i = 0; i < 3; ++i) raw.gyro[i] = static_cast<int16_t>(rx16());
      for (uint8_t i = 0; i < 3; ++i) raw.accel[i] = static_cast<int16_t>(rx16());
      for (uint8_t i = 0; i < 3; ++i) raw.mag[i] = static_cast<int16_t>(rx16());
      raw.mag_valid = rx() != 0;
      uint32_t dt = rx32();
      uint8_t flags = fx::ahrs_fx_update(&f, raw, dt);
      int32_t q[4], ypr[3], bias[3];
      fx::ahrs_fx_quaternion(&f, q);
      fx::ahrs_fx_angles(&f, ypr);
      fx::ahrs_fx_gyro_bias(&f, bias);
      tx('R');
      for (uint8_t i = 0; i < 4; ++i) tx32(q[i]);
      for (uint8_t i = 0; i < 3; ++i) tx32(ypr[i]);
      tx(flags);
      for (uint8_t i = 0; i < 3; ++i) tx32(bias[i]);
    } else if (c == 'M') {
      uint8_t op = rx();
      tx('M');
      if (op == 1) {
        uint8_t k;
        uint16_t y = fx::rsqrt_q15(rx32(), &k);
        tx16(y);
        tx(k);
      } else if (op == 2) {
        tx16(fx::sqrt_q30_to_q15(rx32()));
      } else if (op == 3) {
        int32_t y = static_cast<int32_t>(rx32());
        tx32(fx::atan2_deg_q16(y, static_cast<int32_t>(rx32())));
      } else if (op == 4) {
        tx32(fx::asin_deg_q16(static_cast<int16_t>(rx16())));
      } else if (op == 5) {
        int32_t q[4], ypr[3];
        for (uint8_t i = 0; i < 4; ++i) q[i] = static_cast<int32_t>(rx32());
        fx::ahrs_fx_angles_of(q, static_cast<int32_t>(rx32()), ypr);
        for (uint8_t i = 0; i < 3; ++i) tx32(ypr[i]);
      } else if (op >= 6 && op <= 8) {
        uint16_t a = rx16(), b = rx16();
        int32_t r = op == 6   ? fx::mul_ss(static_cast<int16_t>(a), static_cast<int16_t>(b))
                    : op == 7 ? fx::mul_su(static_cast<int16_t>(a), b)
                              : static_cast<int32_t>(fx::mul_uu(a, b));
        tx32(r);
      } else if (op == 10 || op == 11) {  // calibration on one record (twin.CAL_RECORD)
        fx::Calibration c;
        fx::CalibrationCounts k;
        int16_t v[9];
        for (uint8_t i = 0; i < 9; ++i) c.accel.m[i] = static_cast<int16_t>(rx16());
        for (uint8_t i = 0; i < 9; ++i) c.mag.m[i] = static_cast<int16_t>(rx16());
        for (uint8_t i = 0; i < 3; ++i) k.gyro_bias[i] = static_cast<int16_t>(rx16());
        for (uint8_t i = 0; i < 3; ++i) k.accel_offset[i] = static_cast<int16_t>(rx16());
        for (uint8_t i = 0; i < 3; ++i) k.mag_offset[i] = static_cast<int16_t>(rx16());
        for (uint8_t i = 0; i < 9; ++i) k.gsens_q16[i] = static_cast<int16_t>(rx16());
        k.has_gsens = rx() != 0;
        for (uint8_t i = 0; i < 9; ++i) v[i] = static_cast<int16_t>(rx16());
        if (op == 11) {
          uint8_t be[12];
          for (uint8_t i = 0; i < 6; ++i) {
            be[2 * i] = static_cast<uint8_t>(static_cast<uint16_t>(v[i]) >> 8);
            be[2 * i + 1] = static_cast<uint8_t>(v[i]);
          }
          int16_t out[6];
          fx::calibration_apply_body(c, k, be, be + 6, out, out + 3);
          for (uint8_t i = 0; i < 6; ++i) tx16(static_cast<uint16_t>(out[i]));
        } else {
          fx::calibration_apply(c, k, v, v + 3, nullptr);  // as the app: the field apart
          fx::calibration_apply_field(c, k, v + 6);
          for (uint8_t i = 0; i < 9; ++i) tx16(static_cast<uint16_t>(v[i]));
        }
      } else if (op == 9) {
        fx::Vec3i16 h;
        h.x = static_cast<int16_t>(rx16());
        h.y = static_cast<int16_t>(rx16());
        h.z = static_cast<int16_t>(rx16());
        uint8_t asa[3] = {rx(), rx(), rx()};
        fx::Vec3i16 chip = fx::ak8963_to_chip(h), body = fx::chip_to_body(chip);
        fx::Vec3i16 adj = fx::ak8963_adjust(h, asa);
        tx16(static_cast<uint16_t>(chip.x)); tx16(static_cast<uint16_t>(chip.y)); tx16(static_cast<uint16_t>(chip.z));
        tx16(static_cast<uint16_t>(body.x)); tx16(static_cast<uint16_t>(body.y)); tx16(static_cast<uint16_t>(body.z));
        tx16(static_cast<uint16_t>(adj.x)); tx16(static_cast<uint16_t>(adj.y)); tx16(static_cast<uint16_t>(adj.z));
      }
    } else if (c == 'E') {
      tx('E');
      while (!(UCSR0A & _BV(TXC0))) {
      }
      cli();
      sleep_enable();
      for (;;) sleep_cpu();
    } else {
      tx('?');
    }
  }
}
