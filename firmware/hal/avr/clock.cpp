#include "clock.h"

#include <avr/interrupt.h>

namespace {
volatile uint32_t g_overflows = 0;  // Timer1 overflows: one per 32.768 ms
}

ISR(TIMER1_OVF_vect) { g_overflows = g_overflows + 1; }

// Timer1 starts before the C runtime copies .data and clears .bss (about 0.5 ms on the
// Uno), so the microsecond clock counts from reset: sample timestamps then agree with the
// emulator's clock, and on hardware with the reset line. clock_init() adds the overflow
// interrupt; an overflow before that is pending in TOV1 and is counted once interrupts run.
extern "C" void fx_clock_start() __attribute__((naked, used, section(".init3")));
extern "C" void fx_clock_start() {
  TCCR1A = 0;
  TCCR1B = _BV(CS11);  // normal mode, clk/8: 2 ticks per microsecond
}

// Stack painting: at reset, before .bss is cleared, everything above .bss up to the stack
// pointer gets a pattern; stack_free() counts how much of it is still intact.
extern "C" uint8_t __heap_start;
namespace {
constexpr uint8_t kPaint = 0xC5;
}
extern "C" void fx_paint_stack() __attribute__((naked, used, section(".init3")));
extern "C" void fx_paint_stack() {
  uint8_t* p = &__heap_start;
  const uint8_t* top = reinterpret_cast<uint8_t*>(SP) - 2;
  while (p < top) *p++ = kPaint;
}

namespace fx {
namespace hal {

uint16_t stack_free() {
  // Counted up from .bss, at most kStackScanMax bytes: STATUS calls this every second, and
  // the Mega's 6 KB of free RAM took 4.5 ms to count, longer than a 250 Hz sample period.
  const uint8_t* p = &__heap_start;
  const uint8_t* end = reinterpret_cast<const uint8_t*>(SP);
  if (end > p + kStackScanMax) end = p + kStackScanMax;
  const uint8_t* q = p;
  while (q < end && *q == kPaint) ++q;
  return static_cast<uint16_t>(q - p);
}


void clock_init() {
  TCCR1A = 0;
  TCCR1B = _BV(CS11);  // already running since .init3; kept for clarity
  TIMSK1 = _BV(TOIE1);
}

uint8_t overflows8() { return static_cast<uint8_t>(g_overflows); }  // one byte: atomic

uint32_t micros() {
  const uint8_t sreg = SREG;
  cli();
  uint32_t ovf = g_overflows;
  const uint16_t ticks = TCNT1;
  // An overflow that happened after cli() is pending, not yet counted: a small count means
  // the timer already wrapped.
  if ((TIFR1 & _BV(TOV1)) && ticks < 0x8000) ++ovf;
  SREG = sreg;
  return (ovf << 15) | (ticks >> 1);
}

}  // namespace hal
}  // namespace fx
