#include "twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

#include "board.h"
#include "clock.h"

namespace {

// The transfer the ISR is working on. `done` is set by the ISR when it ends.
struct Transfer {
  uint8_t sla;  // 7-bit address << 1
  const uint8_t* tx;
  uint8_t ntx;
  uint8_t* rx;
  uint8_t nrx;
  uint8_t index;
  volatile bool done;
  volatile fx::BusResult result;
};
Transfer g_xfer;

constexpr uint8_t kRun = _BV(TWINT) | _BV(TWEN) | _BV(TWIE);

// Timer1 itself (2 ticks a microsecond, clock.cpp) for the transfer timeouts: one 16-bit
// read, where micros() would hold interrupts off longer and delay the ISR below on every
// byte. (Atomic: the data-ready ISR reads TCNT1 too, through the shared TEMP register.)
inline uint16_t ticks() {
  const uint8_t sreg = SREG;
  cli();
  const uint16_t t = TCNT1;
  SREG = sreg;
  return t;
}

inline void finish(fx::BusResult r, bool stop) {
  g_xfer.result = r;
  g_xfer.done = true;
  // STOP: TWSTO clears itself once sent; no interrupt follows (ATmega328P 22.7.1).
  TWCR = stop ? (_BV(TWINT) | _BV(TWEN) | _BV(TWSTO)) : (_BV(TWINT) | _BV(TWEN));
}

}  // namespace

// Master transmitter then master receiver, ATmega328P datasheet 22.6-22.7 (status codes
// Tables 22-3 and 22-4; the same on the ATmega2560, chapter 24).
ISR(TWI_vect) {
  switch (TW_STATUS) {
    case TW_START:
    case TW_REP_START:
      // SLA+W first; after the register byte(s) the repeated START turns to SLA+R.
      TWDR = g_xfer.sla;
      TWCR = kRun;
      break;
    case TW_MT_SLA_ACK:
    case TW_MT_DATA_ACK:
      if (g_xfer.index < g_xfer.ntx) {
        TWDR = g_xfer.tx[g_xfer.index++];
        TWCR = kRun;
      } else if (g_xfer.nrx > 0) {
        g_xfer.sla |= TW_READ;
        g_xfer.index = 0;
        TWCR = kRun | _BV(TWSTA);
      } else {
        finish(fx::BusResult::kOk, true);
      }
      break;
    case TW_MT_SLA_NACK:
    case TW_MR_SLA_NACK:
      finish(fx::BusResult::kNackAddress, true);
      break;
    case TW_MT_DATA_NACK:
      finish(fx::BusResult::kNackData, true);
      break;
    case TW_MR_SLA_ACK:
      // ACK every byte but the last, so the slave releases SDA for the STOP.
      TWCR = (g_xfer.nrx > 1) ? (kRun | _BV(TWEA)) : kRun;
      break;
    case TW_MR_DATA_ACK:
      g_xfer.rx[g_xfer.index++] = TWDR;
      TWCR = (g_xfer.index + 1 < g_xfer.nrx) ? (kRun | _BV(TWEA)) : kRun;
      break;
    case TW_MR_DATA_NACK:
      g_xfer.rx[g_xfer.index++] = TWDR;
      finish(fx::BusResult::kOk, true);
      break;
    case TW_MT_ARB_LOST:  // == TW_MR_ARB_LOST
    default:              // TW_BUS_ERROR and anything unexpected
      finish(fx::BusResult::kError, false);
      break;
  }
}

namespace fx {
namespace hal {

void Twi::init(uint32_t scl_hz) {
  scl_hz_ = scl_hz;
  // Internal pull-ups as a fallback; modules carry their own 4.7k-10k to 3.3 V.
  FX_TWI_DDR &= ~(_BV(FX_SDA_BIT) | _BV(FX_SCL_BIT));
  FX_TWI_PORT |= _BV(FX_SDA_BIT) | _BV(FX_SCL_BIT);
  TWSR = 0;  // prescaler 1
  // SCL = F_CPU / (16 + 2 TWBR 4^TWPS) (ATmega328P 22.5.2): 400 kHz -> TWBR = 12.
  TWBR = static_cast<uint8_t>((F_CPU / scl_hz - 16) / 2);
  TWCR = _BV(TWEN);
  // Two byte times (9 bits) in timer ticks: 90 at 400 kHz.
  byte_ticks_x2_ = static_cast<uint16_t>(2UL * 2UL * 9UL * 1000000UL / scl_hz);
}

BusResult Twi::transfer(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx,
                        uint8_t nrx) {
  // A STOP from the previous transfer may still be on the wire.
  uint16_t t0 = ticks();
  while (TWCR & _BV(TWSTO)) {
    if (static_cast<uint16_t>(ticks() - t0) > 400) {  // 200 us
      recover();
      break;
    }
  }
  g_xfer.sla = static_cast<uint8_t>((addr7 << 1) | (ntx == 0 ? TW_READ : TW_WRITE));
  g_xfer.tx = tx;
  g_xfer.ntx = ntx;
  g_xfer.rx = rx;
  g_xfer.nrx = nrx;
  g_xfer.index = 0;
  g_xfer.result = BusResult::kError;
  g_xfer.done = false;
  // Budget: the bytes at the bus rate, twice over, plus 500 us for START/STOP and latency,
  // in ticks; at most 30 ms (the timer wraps at 32.8 ms), which only a transfer of more
  // than 160 bytes at 100 kHz would reach (it takes 23 ms at most even then).
  uint32_t span = 1000u + static_cast<uint32_t>(ntx + nrx + 2u) * byte_ticks_x2_;
  const uint16_t budget = span > 60000u ? 60000u : static_cast<uint16_t>(span);
  t0 = ticks();
  TWCR = kRun | _BV(TWSTA);
  while (!g_xfer.done) {
    if (static_cast<uint16_t>(ticks() - t0) > budget) {
      ++errors_;
      recover();
      return BusResult::kTimeout;
    }
  }
  if (g_xfer.result != BusResult::kOk) ++errors_;
  return g_xfer.result;
}

void Twi::recover() {
  ++recoveries_;
  TWCR = 0;  // TWI off: the pins are GPIOs again
  const uint8_t scl = _BV(FX_SCL_BIT);
  const uint8_t sda = _BV(FX_SDA_BIT);
  FX_TWI_DDR &= ~sda;
  FX_TWI_PORT |= sda;
  // Nine clocks at about 100 kHz: enough for a slave to finish any byte and its ACK.
  for (uint8_t i = 0; i < 9; ++i) {
    FX_TWI_PORT &= ~scl;
    FX_TWI_DDR |= scl;  // drive low
    _delay_us(5);
    FX_TWI_DDR &= ~scl;  // release: the pull-up takes it high
    FX_TWI_PORT |= scl;
    _delay_us(5);
  }
  // STOP by hand: SDA low while SCL is high, then release SDA.
  FX_TWI_PORT &= ~sda;
  FX_TWI_DDR |= sda;
  _delay_us(5);
  FX_TWI_DDR &= ~sda;
  FX_TWI_PORT |= sda;
  _delay_us(5);
  init(scl_hz_);
}

BusResult Twi::write_reg(uint8_t addr7, uint8_t reg, uint8_t value) {
  const uint8_t tx[2] = {reg, value};
  return transfer(addr7, tx, 2, nullptr, 0);
}

BusResult Twi::read_regs(uint8_t addr7, uint8_t reg, uint8_t* out, uint8_t n) {
  return transfer(addr7, &reg, 1, out, n);
}

void Twi::delay_ms(uint16_t ms) {
  const uint32_t t0 = micros();
  while (micros() - t0 < 1000UL * ms) {
  }
}

}  // namespace hal
}  // namespace fx
