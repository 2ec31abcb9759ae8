// Interrupt-driven TWI (I2C) master implementing fx::Bus. One transfer at a time: the ISR
// walks START, SLA+W, register, repeated START, SLA+R and the data bytes; the caller waits
// with a timeout. A transfer that does not finish in time (a slave holding SDA, a stuck
// bus) is aborted and the bus recovered, so no sensor fault can hang the firmware.
#pragma once
#include <stdint.h>

#include "drivers/bus.h"

namespace fx {
namespace hal {

class Twi final : public Bus {
 public:
  void init(uint32_t scl_hz);
  BusResult write_reg(uint8_t addr7, uint8_t reg, uint8_t value) override;
  BusResult read_regs(uint8_t addr7, uint8_t reg, uint8_t* out, uint8_t n) override;
  void delay_ms(uint16_t ms) override;

  uint16_t errors() const { return errors_; }
  uint16_t recoveries() const { return recoveries_; }

 private:
  BusResult transfer(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx, uint8_t nrx);
  // Disables the TWI, clocks SCL nine times as a GPIO so a slave stuck mid-byte lets go of
  // SDA, sends a STOP by hand and re-enables the TWI (the usual I2C bus-clear sequence, as
  // in NXP UM10204 3.1.16).
  void recover();

  uint32_t scl_hz_ = 400000;
  uint16_t byte_ticks_x2_ = 90;  // two 9-bit byte times in Timer1 ticks (init)
  uint16_t errors_ = 0;
  uint16_t recoveries_ = 0;
};

}  // namespace hal
}  // namespace fx
