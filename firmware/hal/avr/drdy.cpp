#include "drdy.h"

#include <avr/io.h>

#include "board.h"

// FX_DRDY_VECT is hal/avr/drdy_isr.S: it counts, stamps the time and starts the sample's
// read when the prefetch is armed (twi.h).
extern "C" {
// Data-ready interrupts since boot, modulo 2^16, which the ISR stamps each read with (the
// prefetch slot's drdy_count): the main loop counts the ones between two samples (at most
// five periods apart before the data-ready timeout), so 16 bits keep the interrupt's
// count and store short.
volatile uint16_t fx_drdy_n = 0;
}

namespace fx {
namespace hal {

void drdy_init() { FX_DRDY_SETUP(); }

}  // namespace hal
}  // namespace fx
