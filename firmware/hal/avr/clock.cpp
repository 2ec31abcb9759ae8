#include "clock.h"

#include <avr/interrupt.h>

#include "uart_isr.h"

// Timer1 overflows: one per 32.768 ms (C linkage: the data-ready ISR, drdy_isr.S, reads the
// time too)
extern "C" {
volatile uint32_t fx_timer1_ovf = 0;
}
#define g_overflows fx_timer1_ovf

ISR(TIMER1_OVF_vect) {
  g_overflows = g_overflows + 1;
  fx::hal::wake_main();
}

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
  SP = FX_UART_TX_AT - 1;  // the stack below the transmit ring, RAM's top page (uart_isr.h)
  uint8_t* p = &__heap_start;
  const uint8_t* top = reinterpret_cast<uint8_t*>(SP) - 2;
  while (p < top) *p++ = kPaint;
}

namespace fx {
namespace hal {

volatile uint8_t g_wake = 0;

namespace {
constexpr uint8_t kScanStep = 32;  // bytes a stack_scan_step() looks at: ~230 cycles
const uint8_t* g_scan = nullptr;   // the next byte of the running count; null: none runs
uint16_t g_stack_free = kStackScanMax;  // the latest whole count
bool g_counted = false;
}  // namespace

uint16_t stack_free() {
  // The first call counts at once (at boot). Later ones return the latest whole count and
  // start the next, which stack_scan_step() carries kScanStep bytes at a time: counting up to
  // kStackScanMax bytes in one go took ~7,000 cycles on the Mega (~2,500 on the Uno) out of
  // the middle of the samples at 1 kHz.
  if (!g_scan) g_scan = &__heap_start;
  if (!g_counted) {
    g_counted = true;
    while (g_scan) stack_scan_step();
  }
  return g_stack_free;
}

__attribute__((noinline)) void stack_scan_step() {
  const uint8_t* p = g_scan;
  if (!p) return;
  const uint8_t* const base = &__heap_start;
  const uint8_t* end = reinterpret_cast<const uint8_t*>(SP);
  if (end > base + kStackScanMax) end = base + kStackScanMax;
  const uint8_t* const step_end = p + kScanStep;
  while (p < end && p < step_end && *p == kPaint) ++p;
  if (p == step_end && p < end) {
    g_scan = p;  // all painted so far: on at the next call
    return;
  }
  const uint16_t n = static_cast<uint16_t>(p - base);
  if (n < g_stack_free) g_stack_free = n;  // (the paint only wears away)
  g_scan = nullptr;
}

void clock_init() {
  TCCR1A = 0;
  TCCR1B = _BV(CS11);  // already running since .init3; kept for clarity
  TIMSK1 = _BV(TOIE1);
}

}  // namespace hal
}  // namespace fx
