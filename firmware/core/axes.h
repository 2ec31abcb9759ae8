// The axis remaps of docs/frames.md and the AK8963 sensitivity adjustment, in integers.
// This is the one place the firmware turns sensor axes into body axes; the filter
// (ahrs_fx.h) only ever sees body axes.
//
//   AK8963 die -> MPU-9250 chip (MPU-9250 product specification 9.1):
//       x_chip = y_ak, y_chip = x_ak, z_chip = -z_ak
//   MPU-9250 chip -> body (module component side up, chip x along the nose):
//       body = (x_chip, -y_chip, -z_chip)
// Negations saturate: -(-32768) is 32767, so no int16 input overflows.
#pragma once
#include <stdint.h>

#include "core/fx_math.h"

namespace fx {

struct Vec3i16 {
  int16_t x, y, z;
};

inline int16_t axes_neg(int16_t v) {
  return v == -32768 ? static_cast<int16_t>(32767) : static_cast<int16_t>(-v);
}

inline Vec3i16 ak8963_to_chip(const Vec3i16& ak) {
  Vec3i16 c = {ak.y, ak.x, axes_neg(ak.z)};
  return c;
}

inline Vec3i16 chip_to_body(const Vec3i16& chip) {
  Vec3i16 b = {chip.x, axes_neg(chip.y), axes_neg(chip.z)};
  return b;
}
// The same on an int16[3], in place
inline void chip_to_body_in_place(int16_t v[3]) {
  const Vec3i16 b = chip_to_body(Vec3i16{v[0], v[1], v[2]});
  v[1] = b.y;
  v[2] = b.z;
}

// AK8963 datasheet 8.3.11: H_adj = H * ((ASA - 128) * 0.5 / 128 + 1)
//                                = H * (256 + ASA - 128) / 256 = H * (ASA + 128) / 256,
// rounded half away from zero and saturated to int16 (ASA up to 255 scales by 1.496).
inline int16_t ak8963_adjust(int16_t h, uint8_t asa) {
  int32_t p = mul_ss(h, static_cast<int16_t>(asa + 128));
  int32_t r = p >= 0 ? (p + 128) >> 8 : -((-p + 128) >> 8);
  if (r > 32767) return 32767;
  if (r < -32768) return -32768;
  return static_cast<int16_t>(r);
}

inline Vec3i16 ak8963_adjust(const Vec3i16& h, const uint8_t asa[3]) {
  Vec3i16 r = {ak8963_adjust(h.x, asa[0]), ak8963_adjust(h.y, asa[1]),
               ak8963_adjust(h.z, asa[2])};
  return r;
}

}  // namespace fx
