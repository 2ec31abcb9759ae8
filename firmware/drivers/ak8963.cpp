#include "ak8963.h"

#include "ak8963_regs.h"

namespace fx {

using namespace ak8963;

SensorError Ak8963::set_mode(uint8_t cntl1) {
  BusResult r = Bus::write_reg(kAddress, CNTL1, cntl1);
  if (r != BusResult::kOk) return from_bus(r);
  uint8_t back = 0;
  r = Bus::read_regs(kAddress, CNTL1, &back, 1);
  if (r != BusResult::kOk) return from_bus(r);
  if (back != cntl1) return SensorError::kVerify;
  cntl1_ = cntl1;
  // AK 6.3: after a mode change, wait at least 100 us before the next one.
  Bus::delay_ms(1);
  return SensorError::kNone;
}

SensorError Ak8963::configure() {
  uint8_t id = 0;
  BusResult r = Bus::read_regs(kAddress, WIA, &id, 1);
  if (r != BusResult::kOk) return from_bus(r);
  if (id != kWia) return SensorError::kWrongId;

  // Fuse ROM can only be read in fuse-ROM access mode, entered from power-down (AK 6.3).
  SensorError e = set_mode(kModePowerDown);
  if (e != SensorError::kNone) return e;
  e = set_mode(kModeFuseRom);
  if (e != SensorError::kNone) return e;
  r = Bus::read_regs(kAddress, ASAX, asa_, 3);
  if (r != BusResult::kOk) return from_bus(r);
  e = set_mode(kModePowerDown);
  if (e != SensorError::kNone) return e;
  return set_mode(kBit16 | kModeContinuous100Hz);
}

void Ak8963::parse(const uint8_t* b, Ak8963Sample* out) {
  out->st1 = b[0];
  for (uint8_t i = 0; i < 3; ++i) {
    out->field[i] = static_cast<int16_t>(b[1 + 2 * i] | (b[2 + 2 * i] << 8));  // little-endian
  }
  out->st2 = b[7];
}

}  // namespace fx
