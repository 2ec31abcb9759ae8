#include "mpu9250.h"

#include "mpu9250_regs.h"

namespace fx {

using namespace mpu9250;

SensorError Mpu9250::probe() {
  uint8_t id = 0;
  const BusResult r = Bus::read_regs(addr_, WHO_AM_I, &id, 1);
  if (r != BusResult::kOk) return from_bus(r);
  who_am_i_ = id;
  if (id == kWhoAmI9250) {
    kind_ = ImuKind::kMpu9250;
  } else if (id == kWhoAmI9255) {
    kind_ = ImuKind::kMpu9255;
  } else {
    kind_ = ImuKind::kUnknown;
    return SensorError::kWrongId;
  }
  return SensorError::kNone;
}

SensorError Mpu9250::write_checked(uint8_t reg, uint8_t value) {
  BusResult r = Bus::write_reg(addr_, reg, value);
  if (r != BusResult::kOk) return from_bus(r);
  uint8_t back = 0;
  r = Bus::read_regs(addr_, reg, &back, 1);
  if (r != BusResult::kOk) return from_bus(r);
  if (back != value) return SensorError::kVerify;
  if (n_checked_ < kChecked) checked_[n_checked_++] = Checked{reg, value};
  return SensorError::kNone;
}

SensorError Mpu9250::configure(const Mpu9250Config& c) {
  SensorError e = probe();
  if (e != SensorError::kNone) return e;

  // H_RESET returns every register to its reset value (RM register 107); PS 4.19 gives
  // 100 ms for the registers to come up after a reset.
  BusResult r = Bus::write_reg(addr_, PWR_MGMT_1, kHReset);
  if (r != BusResult::kOk) return from_bus(r);
  Bus::delay_ms(100);

  n_checked_ = 0;
  check_index_ = 0;
  const Checked sequence[] = {
      {PWR_MGMT_1, kClkSelAuto},           // awake, PLL clock
      {PWR_MGMT_2, 0x00},                  // all six axes on
      {CONFIG, static_cast<uint8_t>(c.dlpf_cfg & 0x07)},
      {SMPLRT_DIV, c.smplrt_div},
      {GYRO_CONFIG, static_cast<uint8_t>((c.gyro_fs & 0x03) << 3)},  // FCHOICE_B = 00
      {ACCEL_CONFIG, static_cast<uint8_t>((c.accel_fs & 0x03) << 3)},
      {ACCEL_CONFIG2, static_cast<uint8_t>(c.accel_dlpf & 0x07)},
      {USER_CTRL, 0x00},                   // own I2C master off, so bypass can work
      // Active high, push-pull, 50 us pulse: one rising edge per sample on the AVR's INT pin.
      {INT_PIN_CFG, kBypassEn},
      {INT_ENABLE, kRawRdy},               // data-ready last, once the rest is in place
  };
  for (const Checked& w : sequence) {
    e = write_checked(w.reg, w.value);
    if (e != SensorError::kNone) return e;
  }
  return SensorError::kNone;
}

void Mpu9250::parse_sample(const uint8_t* b, Mpu9250Sample* out) {
  // Big-endian pairs (RM registers 59..72).
  for (uint8_t i = 0; i < 3; ++i) {
    out->accel[i] = static_cast<int16_t>((b[2 * i] << 8) | b[2 * i + 1]);
    out->gyro[i] = static_cast<int16_t>((b[8 + 2 * i] << 8) | b[8 + 2 * i + 1]);
  }
  out->temp = static_cast<int16_t>((b[6] << 8) | b[7]);
}

SensorError Mpu9250::check_next() {
  if (n_checked_ == 0) return SensorError::kNone;
  if (check_index_ >= n_checked_) check_index_ = 0;
  const Checked& c = checked_[check_index_++];
  uint8_t v = 0;
  const BusResult r = Bus::read_regs(addr_, c.reg, &v, 1);
  if (r != BusResult::kOk) return from_bus(r);
  return v == c.value ? SensorError::kNone : SensorError::kVerify;
}

}  // namespace fx
