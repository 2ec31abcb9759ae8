#include "twi.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>
#include <util/twi.h>

#include "board.h"
#include "clock.h"
#include "twi_isr.h"

// The transfer the ISR is working on. `done` is set by the ISR when it ends. (twi_isr.S
// works on it too, hence C linkage.) Where the next received byte goes is in GPIOR1 (low
// byte) and GPIOR2 (high), which the ISR reads and moves on with in/out (twi_isr.h).
struct Transfer {
  uint8_t sla;  // 7-bit address << 1
  const uint8_t* tx;
  uint8_t ntx;
  uint8_t last;   // the low byte of the last received byte's address
  uint8_t nrx;    // the bytes to receive
  uint8_t index;  // the register bytes sent
  volatile bool done;
  volatile fx::BusResult result;
};
extern "C" {
Transfer fx_twi_xfer;
// TWI_vect (twi_isr.S) moves a transfer on and calls this for the statuses that end it.
void fx_twi_event() __attribute__((used));
}
static_assert(__builtin_offsetof(Transfer, sla) == TWI_X_SLA &&
                  __builtin_offsetof(Transfer, tx) == TWI_X_TX &&
                  __builtin_offsetof(Transfer, ntx) == TWI_X_NTX &&
                  __builtin_offsetof(Transfer, last) == TWI_X_LAST &&
                  __builtin_offsetof(Transfer, nrx) == TWI_X_NRX &&
                  __builtin_offsetof(Transfer, index) == TWI_X_INDEX,
              "the offsets of hal/avr/twi_isr.h");
#define g_xfer fx_twi_xfer

// The prefetch (twi.h): its configuration, and two slots so that one sample can be read
// while the previous one waits to be collected. Slots are used in turn, so they are
// collected in the order they were read. A slot is kFree (armed, waiting for a data-ready),
// kPending (kicked while a blocking transfer held the bus), kRunning (on the wire) or
// kEnded (waiting for collect()). The data-ready ISR (drdy_isr.S) kicks it, hence C linkage
// and the offsets asserted below.
enum SlotState : uint8_t { kFree = 0, kPending, kRunning, kEnded };
// (The ISRs write a slot's Prefetch before they set it kEnded; the main loop reads it only
// after, until it frees it.)
struct Slot {
  volatile uint8_t state;
  fx::hal::Twi::Prefetch p;   // what collect() hands out
};
struct Prefetcher {
  volatile bool armed;
  uint8_t sla7, reg, n;       // the first burst
  uint8_t sla7_2, reg_2, n_2; // the second
  volatile bool chain;        // the next read to start carries the second burst
  uint16_t budget_1;          // ticks: the first burst alone, and both
  uint16_t budget_2;
  // the slot on the wire
  volatile uint8_t run;       // its index, kNone when none
  volatile bool in_second;
  volatile uint16_t t0;       // ticks at its START
  uint16_t budget;
  uint8_t kick;               // the slot the next data-ready uses
  uint8_t take;               // the slot collect() looks at
  Slot slot[2];
};
extern "C" {
Prefetcher fx_twi_pf;
volatile bool fx_twi_blocking = false;  // a blocking transfer owns the bus
}
#define g_pf fx_twi_pf
#define g_blocking fx_twi_blocking
static_assert(__builtin_offsetof(Prefetcher, armed) == PF_ARMED &&
                  __builtin_offsetof(Prefetcher, sla7) == PF_SLA7 &&
                  __builtin_offsetof(Prefetcher, reg) == PF_REG &&
                  __builtin_offsetof(Prefetcher, n) == PF_N &&
                  __builtin_offsetof(Prefetcher, chain) == PF_CHAIN &&
                  __builtin_offsetof(Prefetcher, budget_1) == PF_BUDGET_1 &&
                  __builtin_offsetof(Prefetcher, budget_2) == PF_BUDGET_2 &&
                  __builtin_offsetof(Prefetcher, run) == PF_RUN &&
                  __builtin_offsetof(Prefetcher, in_second) == PF_IN_SECOND &&
                  __builtin_offsetof(Prefetcher, t0) == PF_T0 &&
                  __builtin_offsetof(Prefetcher, budget) == PF_BUDGET &&
                  __builtin_offsetof(Prefetcher, kick) == PF_KICK &&
                  __builtin_offsetof(Prefetcher, slot) == PF_SLOT &&
                  sizeof(Slot) == PF_SLOT_SIZE &&
                  __builtin_offsetof(Slot, state) == S_STATE &&
                  __builtin_offsetof(Slot, p.result) == S_RESULT &&
                  __builtin_offsetof(Slot, p.result_2) == S_RESULT_2 &&
                  __builtin_offsetof(Slot, p.second) == S_SECOND &&
                  __builtin_offsetof(Slot, p.drdy_count) == S_DRDY_COUNT &&
                  __builtin_offsetof(Slot, p.drdy_t_us) == S_DRDY_T &&
                  __builtin_offsetof(Slot, p.bytes) == S_BYTES &&
                  __builtin_offsetof(Transfer, done) == TWI_X_DONE &&
                  __builtin_offsetof(Transfer, result) == TWI_X_RESULT &&
                  kPending == S_PENDING && kRunning == S_RUNNING && kEnded == S_ENDED &&
                  static_cast<uint8_t>(fx::BusResult::kError) == BUS_ERROR,
              "the offsets of hal/avr/twi_isr.h");

namespace {

constexpr uint8_t kNone = 0xFF;
// The main loop has something to collect or start: wake it (clock.h)
inline void main_due() { fx::hal::wake_main(); }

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

// Starts a transfer (the bus idle, no STOP still on the wire): g_xfer set up, the receive
// pointer in GPIOR1/GPIOR2, START. In drdy_isr.S, whose prefetch start shares the steps.
extern "C" void fx_twi_start(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx,
                             uint8_t nrx);
#define start fx_twi_start

// The slot on the wire has ended with r (for its current burst); interrupts off.
void slot_ended(fx::BusResult r) {
  Slot& s = g_pf.slot[g_pf.run];
  if (g_pf.in_second) {
    s.p.result_2 = r;  // the first burst's bytes stand whatever this one did
  } else {
    s.p.result = r;
  }
  s.state = kEnded;
  g_pf.run = kNone;
  main_due();
}

inline void finish(fx::BusResult r, bool stop) {
  if (g_pf.run != kNone) {
    Slot& s = g_pf.slot[g_pf.run];
    if (r == fx::BusResult::kOk && s.p.second && !g_pf.in_second) {
      // The second burst through a repeated START: no STOP between, one transaction.
      s.p.result = r;
      g_pf.in_second = true;
      start(g_pf.sla7_2, &g_pf.reg_2, 1, s.p.bytes_2, g_pf.n_2);
      return;
    }
    slot_ended(r);
  }
  g_xfer.result = r;
  g_xfer.done = true;
  // STOP: TWSTO clears itself once sent; no interrupt follows (ATmega328P 22.7.1).
  TWCR = stop ? (_BV(TWINT) | _BV(TWEN) | _BV(TWSTO)) : (_BV(TWINT) | _BV(TWEN));
}

// The pending slot `i` onto the wire (interrupts off). False, leaving it pending, while
// the previous transfer's STOP is still being sent. In drdy_isr.S, whose data-ready ISR
// starts a slot with the same steps.
extern "C" bool fx_twi_start_slot(uint8_t i);
#define start_slot fx_twi_start_slot

// (interrupts off) Sleeps until the next interrupt, which any of a transfer's bytes is;
// interrupts on after. A waiting loop's check then runs once a byte instead of spinning
// (~3,000 cycles of a register check at 1 kHz). On a stuck bus the data-ready interrupt or
// the timer's overflow (at most 32.8 ms away) wakes it for the budget check, as they wake
// the main loop. (The instruction after SLEEP is no cli: app.cpp's main loop tells why.)
inline void nap() { __asm__ __volatile__("sei\n\tsleep\n\tnop" ::: "memory"); }

// Waits up to 200 us for the previous transfer's STOP to leave the wire; false when it is
// stuck.
bool stop_sent() {
  const uint16_t t0 = ticks();
  while (TWCR & _BV(TWSTO)) {
    if (static_cast<uint16_t>(ticks() - t0) > 400) return false;
  }
  return true;
}

// The pending slot, if any (interrupts off).
uint8_t pending_slot() {
  for (uint8_t i = 0; i < 2; ++i) {
    if (g_pf.slot[i].state == kPending) return i;
  }
  return kNone;
}

}  // namespace

// The statuses that end a transfer; TWI_vect (twi_isr.S) moves it on through the others:
// START / repeated START (SLA+R/W), SLA+W and register bytes acknowledged (the next byte,
// or a repeated START to read), SLA+R acknowledged, data bytes received and acknowledged,
// and ends a read at its last byte itself but for the turn to a prefetch's second burst.
// Master transmitter then master receiver, ATmega328P datasheet 22.6-22.7 (status codes
// Tables 22-3 and 22-4; the same on the ATmega2560, chapter 24).
void fx_twi_event() {
  switch (TW_STATUS) {
    case TW_MT_SLA_ACK:
    case TW_MT_DATA_ACK:  // a write's last byte (TWI_vect sends the others)
      finish(fx::BusResult::kOk, true);
      break;
    case TW_MT_SLA_NACK:
    case TW_MR_SLA_NACK:
      finish(fx::BusResult::kNackAddress, true);
      break;
    case TW_MT_DATA_NACK:
      finish(fx::BusResult::kNackData, true);
      break;
    case TW_MR_DATA_NACK:  // the last byte, not acknowledged, so the slave lets go of SDA
      *reinterpret_cast<uint8_t*>(GPIOR1 | (GPIOR2 << 8)) = TWDR;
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

uint32_t Twi::scl_hz_;
uint16_t Twi::byte_ticks_x2_;
uint16_t Twi::errors_;
uint16_t Twi::recoveries_;

void Twi::init(uint32_t scl_hz) {
  scl_hz_ = scl_hz;
  g_pf.run = kNone;  // (recover() has ended any read on the wire)
  // Internal pull-ups as a fallback; modules carry their own 4.7k-10k to 3.3 V.
  FX_TWI_DDR &= ~(_BV(FX_SDA_BIT) | _BV(FX_SCL_BIT));
  FX_TWI_PORT |= _BV(FX_SDA_BIT) | _BV(FX_SCL_BIT);
  TWSR = 0;  // prescaler 1 (TWPS 0: TWI_vect reads TWSR as the status, unmasked)
  // SCL = F_CPU / (16 + 2 TWBR 4^TWPS) (ATmega328P 22.5.2): 400 kHz -> TWBR = 12.
  TWBR = static_cast<uint8_t>((F_CPU / scl_hz - 16) / 2);
  TWCR = _BV(TWEN);
  // Two byte times (9 bits) in timer ticks: 90 at 400 kHz.
  byte_ticks_x2_ = static_cast<uint16_t>(2UL * 2UL * 9UL * 1000000UL / scl_hz);
}

// Budget for a transfer of `nbytes` (addresses included): the bytes at the bus rate, twice
// over, plus 500 us for START/STOP and latency, in ticks; at most 30 ms (the timer wraps at
// 32.8 ms), which only a transfer of more than 160 bytes at 100 kHz would reach (it takes
// 23 ms at most even then).
// Out of line: arm() and arm_second() call it too.
__attribute__((noinline)) uint16_t Twi::budget_ticks(uint8_t nbytes) {
  const uint32_t span = 1000u + static_cast<uint32_t>(nbytes) * byte_ticks_x2_;
  return span > 60000u ? 60000u : static_cast<uint16_t>(span);
}

BusResult Twi::transfer(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx,
                        uint8_t nrx) {
  // From here on a data-ready's kick waits (kPending) for this transfer.
  off_wire();
  g_blocking = true;
  sei();
  if (!stop_sent()) recover();  // a STOP from the previous transfer may still be on the wire
  const uint16_t budget = budget_ticks(static_cast<uint8_t>(ntx + nrx + 2u));
  const uint16_t t0 = ticks();
  start(addr7, tx, ntx, rx, nrx);
  BusResult r;
  for (;;) {
    cli();
    if (g_xfer.done) {
      sei();
      r = g_xfer.result;
      if (r != BusResult::kOk) ++errors_;
      break;
    }
    nap();
    if (static_cast<uint16_t>(ticks() - t0) > budget) {
      ++errors_;
      recover();
      r = BusResult::kTimeout;
      break;
    }
  }
  // A data-ready that came meanwhile has its read started now.
  cli();
  g_blocking = false;
  start_pending();
  sei();
  return r;
}

// (interrupts off) A pending slot onto the wire, once the STOP before it has gone.
void Twi::start_pending() {
  const uint8_t i = pending_slot();
  if (i == kNone) return;
  if (stop_sent() && start_slot(i)) return;
  g_pf.slot[i].p.result = BusResult::kTimeout;  // the STOP is stuck
  g_pf.slot[i].state = kEnded;
  main_due();
}

// Returns, interrupts off, once no prefetch is on the wire: it ends, or outlives its budget
// and is failed, the bus recovered.
void Twi::off_wire() {
  for (;;) {
    cli();
    if (g_pf.run == kNone) return;
    nap();
    if (overdue()) abort_prefetch();
  }
}

bool Twi::overdue() {
  return g_pf.run != kNone && static_cast<uint16_t>(ticks() - g_pf.t0) > g_pf.budget;
}

void Twi::abort_prefetch() {
  cli();
  TWCR = 0;  // no TWI interrupt from here on
  if (g_pf.run != kNone) slot_ended(BusResult::kTimeout);
  sei();
  recover();  // (collect() counts the error)
}

void Twi::arm(uint8_t addr7, uint8_t reg, uint8_t n) {
  disarm();
  g_pf.sla7 = addr7;
  g_pf.reg = reg;
  g_pf.n = n > kPrefetchMax ? kPrefetchMax : n;
  g_pf.budget_1 = budget_ticks(static_cast<uint8_t>(g_pf.n + 3u));
  g_pf.budget_2 = g_pf.budget_1;
  g_pf.n_2 = 0;
  g_pf.chain = false;
  g_pf.kick = g_pf.take = 0;
  g_pf.slot[0].state = g_pf.slot[1].state = kFree;
  g_pf.armed = true;  // (disarm() has left no read on the wire)
}

void Twi::arm_second(uint8_t addr7, uint8_t reg, uint8_t n) {
  g_pf.sla7_2 = addr7;
  g_pf.reg_2 = reg;
  g_pf.n_2 = n > kSecondMax ? kSecondMax : n;
  g_pf.budget_2 = budget_ticks(static_cast<uint8_t>(g_pf.n + g_pf.n_2 + 6u));
}

void Twi::chain_next() {
  if (g_pf.n_2) g_pf.chain = true;
}

void Twi::disarm() {
  g_pf.armed = false;  // no kick from here on
  off_wire();
  sei();
}

const Twi::Prefetch* Twi::collect() {
  cli();
  if (!g_blocking && g_pf.run == kNone &&
      (g_pf.slot[0].state == kPending || g_pf.slot[1].state == kPending)) {
    start_pending();  // its kick found a STOP on the wire
  }
  sei();
  if (overdue()) abort_prefetch();
  const Slot& s = g_pf.slot[g_pf.take];
  if (s.state != kEnded) return nullptr;
  const Prefetch& p = s.p;
  if (p.result != BusResult::kOk || (p.second && p.result_2 != BusResult::kOk)) ++errors_;
  return &p;
}

void Twi::release() {
  cli();
  Slot& s = g_pf.slot[g_pf.take];
  if (s.state == kEnded) {
    s.state = kFree;
    g_pf.take ^= 1;
    if (g_pf.slot[g_pf.take].state == kEnded) main_due();  // the next waits too
  }
  sei();
}

void Twi::recover() {
  ++recoveries_;
  cli();
  if (g_pf.run != kNone) slot_ended(BusResult::kTimeout);  // the read it interrupts failed
  sei();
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

}  // namespace hal

// fx::Bus (drivers/bus.h) on the TWI master: the board's one bus is a hal::Twi.
BusResult Bus::write_reg(uint8_t addr7, uint8_t reg, uint8_t value) {
  const uint8_t tx[2] = {reg, value};
  return hal::Twi::transfer(addr7, tx, 2, nullptr, 0);
}

BusResult Bus::read_regs(uint8_t addr7, uint8_t reg, uint8_t* out, uint8_t n) {
  return hal::Twi::transfer(addr7, &reg, 1, out, n);
}

void Bus::delay_ms(uint16_t ms) {
  const uint32_t t0 = hal::micros();
  while (hal::micros() - t0 < 1000UL * ms) {
  }
}

}  // namespace fx
