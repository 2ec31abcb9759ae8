#include "drdy.h"

#include <avr/interrupt.h>

#include "board.h"
#include "clock.h"
#include "twi.h"

namespace {
volatile uint32_t g_count = 0;
}  // namespace

ISR(FX_DRDY_VECT) {
  const uint32_t n = g_count + 1;
  g_count = n;
  fx::hal::twi_prefetch_kick(n, fx::hal::micros());  // the sample's read, when armed (twi.h)
}

namespace fx {
namespace hal {

void drdy_init() { FX_DRDY_SETUP(); }

uint32_t drdy_count() {
  const uint8_t sreg = SREG;
  cli();
  const uint32_t n = g_count;
  SREG = sreg;
  return n;
}

}  // namespace hal
}  // namespace fx
