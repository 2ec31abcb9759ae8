// MPU-9250 registers used by fixahrs. Numbers and bit positions from InvenSense
// "MPU-9250 Register Map and Descriptions", RM-MPU-9250A-00 rev 1.6 (cited as "RM, register
// N"), and the product specification PS-MPU-9250A-01 rev 1.1 ("PS").
#pragma once
#include <stdint.h>

namespace fx {
namespace mpu9250 {

constexpr uint8_t kAddressAd0Low = 0x68;   // PS 7.1: AD0 pin selects 0x68 / 0x69
constexpr uint8_t kAddressAd0High = 0x69;

constexpr uint8_t SMPLRT_DIV = 0x19;    // RM register 25: rate = internal / (1 + div)
constexpr uint8_t CONFIG = 0x1A;        // RM register 26: DLPF_CFG bits 2:0
constexpr uint8_t GYRO_CONFIG = 0x1B;   // RM register 27: GYRO_FS_SEL bits 4:3, FCHOICE_B 1:0
constexpr uint8_t ACCEL_CONFIG = 0x1C;  // RM register 28: ACCEL_FS_SEL bits 4:3
constexpr uint8_t ACCEL_CONFIG2 = 0x1D; // RM register 29: A_DLPFCFG bits 2:0, FCHOICE_B bit 3
constexpr uint8_t INT_PIN_CFG = 0x37;   // RM register 55
constexpr uint8_t INT_ENABLE = 0x38;    // RM register 56
constexpr uint8_t INT_STATUS = 0x3A;    // RM register 58, read-only
constexpr uint8_t ACCEL_XOUT_H = 0x3B;  // RM registers 59..64, big-endian int16
constexpr uint8_t TEMP_OUT_H = 0x41;    // RM registers 65..66
constexpr uint8_t GYRO_XOUT_H = 0x43;   // RM registers 67..72
constexpr uint8_t USER_CTRL = 0x6A;     // RM register 106: I2C_MST_EN bit 5
constexpr uint8_t PWR_MGMT_1 = 0x6B;    // RM register 107: reset value 0x01
constexpr uint8_t PWR_MGMT_2 = 0x6C;    // RM register 108
constexpr uint8_t WHO_AM_I = 0x75;      // RM register 117

// Burst from ACCEL_XOUT_H through GYRO_ZOUT_L: accel (6), temp (2), gyro (6).
constexpr uint8_t kSampleBytes = 14;
constexpr uint8_t kSampleAccelAt = ACCEL_XOUT_H - ACCEL_XOUT_H;  // the burst's offsets
constexpr uint8_t kSampleGyroAt = GYRO_XOUT_H - ACCEL_XOUT_H;

// PWR_MGMT_1 (RM register 107)
constexpr uint8_t kHReset = 1 << 7;
constexpr uint8_t kSleep = 1 << 6;
constexpr uint8_t kClkSelAuto = 0x01;  // best available clock: the gyro PLL once it is ready

// INT_PIN_CFG (RM register 55)
constexpr uint8_t kIntActiveLow = 1 << 7;
constexpr uint8_t kIntOpenDrain = 1 << 6;
constexpr uint8_t kIntLatch = 1 << 5;      // else a 50 us pulse
constexpr uint8_t kIntAnyReadClears = 1 << 4;
constexpr uint8_t kBypassEn = 1 << 1;      // AUX I2C pins join the main bus: AK8963 at 0x0C

// INT_ENABLE (RM register 56) and INT_STATUS (RM register 58)
constexpr uint8_t kRawRdy = 1 << 0;

// USER_CTRL (RM register 106)
constexpr uint8_t kI2cMstEn = 1 << 5;

// WHO_AM_I values (RM register 117; the MPU-9255 answers 0x73).
constexpr uint8_t kWhoAmI9250 = 0x71;
constexpr uint8_t kWhoAmI9255 = 0x73;

// Full-scale codes (RM registers 27, 28) and their sensitivities (PS 3.1, 3.2).
constexpr uint16_t kGyroRangeDps[4] = {250, 500, 1000, 2000};
constexpr uint8_t kAccelRangeG[4] = {2, 4, 8, 16};

// Internal sample rate with the DLPF on (DLPF_CFG 1..6, FCHOICE_B = 0): RM register 25.
constexpr uint16_t kInternalRateHz = 1000;

}  // namespace mpu9250
}  // namespace fx
