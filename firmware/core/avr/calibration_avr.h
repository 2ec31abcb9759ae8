// The AVR assembly of calibration_apply (calibration_avr.S): its C interface and the
// structure offsets it uses, checked by static_assert in core/calibration.cpp.
#pragma once

// fx::Calibration
#define C_ACCEL_M 30     // Matrix3Q14 accel
#define C_MAG_M 54       // Matrix3Q14 mag
// fx::CalibrationCounts
#define K_GBIAS 0        // int16_t gyro_bias[3]
#define K_AOFF 6         // int16_t accel_offset[3]
#define K_MOFF 12        // int16_t mag_offset[3]
#define K_GSENS 18       // int16_t gsens_q16[9]
#define K_HAS_GSENS 36   // bool has_gsens

#ifndef __ASSEMBLER__
#include <stdint.h>
namespace fx {
struct Calibration;
struct CalibrationCounts;
}
// calibration_apply_body: the counts big-endian in, body axes out; _chip: chip axes out (the
// accelerometer's and gyro's part of calibration_apply).
extern "C" void fx_avr_calibrate_body(const fx::Calibration* c, const fx::CalibrationCounts* k,
                                      const uint8_t* accel_be, const uint8_t* gyro_be,
                                      int16_t* accel, int16_t* gyro);
extern "C" void fx_avr_calibrate_chip(const fx::Calibration* c, const fx::CalibrationCounts* k,
                                      const uint8_t* accel_be, const uint8_t* gyro_be,
                                      int16_t* accel, int16_t* gyro);
extern "C" void fx_avr_calibrate_field(const fx::Calibration* c, const fx::CalibrationCounts* k,
                                       int16_t* mag);
#endif
