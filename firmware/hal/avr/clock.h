// Microsecond clock on Timer1 (prescaler 8: 2 ticks per us at 16 MHz), 32-bit, wraps after
// 71.6 minutes. Also the cycle probes that the emulator's benchmarks read.
#pragma once
#include <avr/io.h>
#include <stdint.h>

namespace fx {
namespace hal {

void clock_init();
// Safe with interrupts on or off (also inside an ISR). In clock_us.S, whose read the
// data-ready interrupt stamps samples with too.
extern "C" uint32_t fx_micros();
inline uint32_t micros() { return fx_micros(); }
// micros() with interrupts already off (clock_us.S).
extern "C" uint32_t fx_clock_us();
inline uint32_t clock_us_irq_off() { return fx_clock_us(); }
// The main loop's wake flag: set (by the interrupts, and by main-loop code that leaves work
// for the next iteration) when the loop has something to do: a bus transfer to collect or
// start (twi.cpp), a received byte (uart.cpp), a Timer1 overflow (one every 32.768 ms: its
// timeouts). The loop sleeps while it is clear and clears it when it wakes; the other
// interrupts (a sample's bus bytes, the UART sending) leave it alone, so after them the
// loop's check is one load.
extern volatile uint8_t g_wake __asm__("fx_wake");  // (the name drdy_isr.S uses)
inline void wake_main() { g_wake = 1; }

// Least free RAM since boot: bytes between the end of .bss and the stack that the stack has
// never reached (RAM is painted with a pattern at reset), counted up to kStackScanMax: that
// value means at least as much (the Uno's whole stack region is smaller). Counted at the
// first call; later calls return the latest count and start the next, which the main loop
// carries on a few bytes at a time with stack_scan_step() (so a count is at most about one
// call old).
constexpr uint16_t kStackScanMax = 1024;
uint16_t stack_free();
void stack_scan_step();

// Benchmark probes: the emulator times the cycles between a probe's start and end write to
// GPIOR0 (docs/emulator.md). Two cycles each on the board, harmless without an emulator.
inline void probe_begin(uint8_t id) { GPIOR0 = static_cast<uint8_t>((id << 1) | 1); }
inline void probe_end(uint8_t id) { GPIOR0 = static_cast<uint8_t>(id << 1); }

}  // namespace hal
}  // namespace fx
