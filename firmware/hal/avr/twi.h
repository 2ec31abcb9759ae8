// Interrupt-driven TWI (I2C) master, the board's fx::Bus (drivers/bus.h). One transfer at a time: the ISR
// walks START, SLA+W, register, repeated START, SLA+R and the data bytes; the caller waits
// with a timeout. A transfer that does not finish in time (a slave holding SDA, a stuck
// bus) is aborted and the bus recovered, so no sensor fault can hang the firmware.
//
// Besides those blocking transfers, one burst read can be armed as the *prefetch*: the
// data-ready ISR starts it (hal/avr/drdy_isr.S), the TWI ISR carries it to the end, and the
// main loop collects the bytes while the next sample's read may already be on the wire.
// So the bus time (a 14-byte burst is ~380 us at 400 kHz) costs the CPU only its
// interrupts, and a sample's processing can overlap the next sample's read. Two buffers:
// a sample can wait uncollected while the next is read, so one long sample (a STATUS
// frame, a register check) costs no data. A kick that finds a blocking transfer on the bus
// waits for it (pending) and starts when it ends; a kick that finds both buffers full is
// refused: the main loop counts that sample as dropped (from the data-ready counts).
#pragma once
#include <stdint.h>

#include "drivers/bus.h"

namespace fx {
namespace hal {

class Twi final : public Bus {
 public:
  static void init(uint32_t scl_hz);
  // (write_reg, read_regs and delay_ms are fx::Bus's, defined in twi.cpp)

  // The prefetch: `n` (at most kPrefetchMax) bytes from `reg` of `addr7` on every
  // data-ready, until disarm(). disarm() waits for a read on the wire to end.
  static constexpr uint8_t kPrefetchMax = 14;
  void arm(uint8_t addr7, uint8_t reg, uint8_t n);
  // A second burst (at most kSecondMax bytes) that a prefetch can carry after the first,
  // through a repeated START: the next prefetch to start does, once, after chain_next().
  static constexpr uint8_t kSecondMax = 8;
  void arm_second(uint8_t addr7, uint8_t reg, uint8_t n);
  void chain_next();
  void disarm();
  // A prefetch that has ended (kOk, or how it failed, kTimeout when it outlived its budget:
  // the bus was then recovered), with the bytes, the data-ready count and time that started
  // it: its buffer itself (twi.cpp's slot), read in place, valid until release(), which
  // lets the next kick read into it. Null while none has ended.
  struct Prefetch {
    BusResult result;
    BusResult result_2;   // the second burst's (see second_result())
    bool second;          // the second burst was read (or tried) with it
    uint16_t drdy_count;  // (drdy.h: modulo 2^16)
    uint32_t drdy_t_us;
    uint8_t bytes[kPrefetchMax];
    uint8_t bytes_2[kSecondMax];
    BusResult second_result() const { return result == BusResult::kOk ? result_2 : result; }
  };
  const Prefetch* collect();
  void release();
  // The interrupts wake the main loop (clock.h, wake_main) when a read has ended and waits
  // for collect(), a kick needs the main loop to start its read, or a read was still on
  // the wire at the next data-ready (collect() then checks its budget; without data-ready,
  // the next timer overflow wakes the loop for that).

  static uint16_t errors() { return errors_; }
  static uint16_t recoveries() { return recoveries_; }

 private:
  friend class fx::Bus;  // its write_reg and read_regs are transfers
  static BusResult transfer(uint8_t addr7, const uint8_t* tx, uint8_t ntx, uint8_t* rx,
                            uint8_t nrx);
  static uint16_t budget_ticks(uint8_t nbytes);
  static void start_pending();
  static void off_wire();
  static void abort_prefetch();
  static bool overdue();
  // Disables the TWI, clocks SCL nine times as a GPIO so a slave stuck mid-byte lets go of
  // SDA, sends a STOP by hand and re-enables the TWI (the usual I2C bus-clear sequence, as
  // in NXP UM10204 3.1.16).
  static void recover();

  // A build has one TWI master (drivers/bus.h): its state is static, so the bus calls need
  // no object, and the drivers hold none.
  static uint32_t scl_hz_;         // both set by init(), before any transfer
  static uint16_t byte_ticks_x2_;  // two 9-bit byte times in Timer1 ticks
  static uint16_t errors_;
  static uint16_t recoveries_;
};

}  // namespace hal
}  // namespace fx
