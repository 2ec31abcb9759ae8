// Data-ready from the MPU-9250 INT pin on an external interrupt (board.h), rising edge.
// The ISR only stamps the time and counts; the main loop reads the sample.
#pragma once
#include <stdint.h>

namespace fx {
namespace hal {

struct DrdyEvent {
  uint32_t count;  // interrupts since boot
  uint32_t t_us;   // time of the latest one
};

void drdy_init();
DrdyEvent drdy_latest();
// Whether a data-ready came after the `handled`-th. For the sleep check, which runs with
// interrupts off: a leaf without a stack frame (drdy_latest's prologue and epilogue there
// held the next data-ready's timestamp back by up to 9 us).
bool drdy_since(uint32_t handled);

}  // namespace hal
}  // namespace fx
