#include "drdy.h"

#include <avr/interrupt.h>

#include "board.h"

// FX_DRDY_VECT is hal/avr/drdy_isr.S: it counts, stamps the time and starts the sample's
// read when the prefetch is armed (twi.h).
extern "C" {
volatile uint32_t fx_drdy_n = 0;  // data-ready interrupts since boot
}

namespace fx {
namespace hal {

void drdy_init() { FX_DRDY_SETUP(); }

uint32_t drdy_count() {
  const uint8_t sreg = SREG;
  cli();
  const uint32_t n = fx_drdy_n;
  SREG = sreg;
  return n;
}

}  // namespace hal
}  // namespace fx
