// Data-ready from the MPU-9250 INT pin on an external interrupt (board.h), rising edge.
// The ISR stamps the time, counts, and starts the sample's read when the TWI prefetch is
// armed (twi.h), which carries the count and the time to the main loop.
#pragma once
#include <stdint.h>

namespace fx {
namespace hal {

void drdy_init();

}  // namespace hal
}  // namespace fx
