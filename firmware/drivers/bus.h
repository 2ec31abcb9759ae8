// The small bus a sensor driver sees: register writes, burst reads and a delay.
// Drivers include nothing else. A build has one bus, so the calls are direct, not virtual
// (the drivers' eleven virtual calls and the vtable cost the Uno ~120 B of flash), and
// static: a driver holds no reference to it (loading one before each call cost the Uno
// ~60 B). The platform derives its bus master from this class and defines the three
// members for it, the AVR build on the TWI peripheral (hal/avr/twi.cpp); a host test would
// define them on a register-file mock.
#pragma once
#include <stdint.h>

namespace fx {

enum class BusResult : uint8_t {
  kOk = 0,
  kNackAddress,  // nobody acknowledged SLA+R/W: device absent or not reachable
  kNackData,     // the device refused a byte
  kTimeout,      // the transfer did not finish in time (bus stuck); the bus was recovered
  kError,        // arbitration lost or a bus error
};

class Bus {
 public:
  static BusResult write_reg(uint8_t addr7, uint8_t reg, uint8_t value);
  static BusResult read_regs(uint8_t addr7, uint8_t reg, uint8_t* out, uint8_t n);
  static void delay_ms(uint16_t ms);

 protected:
  Bus() = default;
  ~Bus() = default;
};

}  // namespace fx
