#include "drdy.h"

#include <avr/interrupt.h>

#include "board.h"
#include "clock.h"

namespace {
volatile uint32_t g_count = 0;
volatile uint32_t g_t_us = 0;
}  // namespace

ISR(FX_DRDY_VECT) {
  g_t_us = fx::hal::micros();
  g_count = g_count + 1;
}

namespace fx {
namespace hal {

void drdy_init() { FX_DRDY_SETUP(); }

bool drdy_since(uint32_t handled) { return g_count != handled; }  // callers hold cli

DrdyEvent drdy_latest() {
  const uint8_t sreg = SREG;
  cli();
  const DrdyEvent e{g_count, g_t_us};
  SREG = sreg;
  return e;
}

}  // namespace hal
}  // namespace fx
