#include "settings.h"

#include "crc16.h"
#include "flash_str.h"

namespace fx {

namespace {

// The image body: these fields of Settings in this order, each little-endian, as
// docs/protocol.md gives them. Every target of this code (AVR, x86-64, AArch64) is
// little-endian, as the image is: a field's bytes in memory are its encoding. One table
// and one loop for both directions keep the Uno's copy of the layout small.
struct Field {
  uint8_t offset;
  uint8_t size;
};
#define FX_FIELD(f) {offsetof(Settings, f), sizeof(Settings::f)}
constexpr Field kBody[] FX_PROGMEM = {
    FX_FIELD(rate_hz),   FX_FIELD(gyro_fs), FX_FIELD(accel_fs),    FX_FIELD(mode_9dof),
    FX_FIELD(beta_q16),  FX_FIELD(zeta_q24), FX_FIELD(decl_cdeg),  FX_FIELD(baud),
    FX_FIELD(stream_text), FX_FIELD(raw_on), FX_FIELD(att_on),
    FX_FIELD(cal),  // Calibration's 36 int16, in its declaration order
};
#undef FX_FIELD
constexpr size_t body_size(size_t i) {
  return i < sizeof(kBody) / sizeof(kBody[0]) ? kBody[i].size + body_size(i + 1) : 0;
}
static_assert(body_size(0) == kSettingsBody, "settings image body size");
static_assert(sizeof(Calibration) == 72, "calibration is 36 int16");

// Settings fields to the body (to_body) or back.
void copy_body(Settings* s, uint8_t* body, bool to_body) {
  for (const Field& f : kBody) {
    Field k;
    flash_copy(&k, &f, sizeof(k));
    uint8_t* p = reinterpret_cast<uint8_t*>(s) + k.offset;
    for (uint8_t i = 0; i < k.size; ++i, ++body) {
      if (to_body) {
        *body = p[i];
      } else {
        p[i] = *body;
      }
    }
  }
}

}  // namespace

void settings_encode(const Settings& s, uint8_t image[kSettingsImage]) {
  image[0] = 'F';
  image[1] = 'X';
  image[2] = kSettingsVersion;
  image[3] = kSettingsBody;
  copy_body(const_cast<Settings*>(&s), image + 4, true);  // reads s only
  const uint16_t crc = crc16_ccitt(image, kSettingsImage - 2);
  image[kSettingsImage - 2] = static_cast<uint8_t>(crc);
  image[kSettingsImage - 1] = static_cast<uint8_t>(crc >> 8);
}

bool settings_decode(const uint8_t image[kSettingsImage], Settings* out) {
  if (image[0] != 'F' || image[1] != 'X' || image[2] != kSettingsVersion ||
      image[3] != kSettingsBody) {
    return false;
  }
  const uint16_t crc = static_cast<uint16_t>(image[kSettingsImage - 2] |
                                             (image[kSettingsImage - 1] << 8));
  if (crc != crc16_ccitt(image, kSettingsImage - 2)) return false;
  Settings s;
  copy_body(&s, const_cast<uint8_t*>(image) + 4, false);  // reads the image only
  if (!settings_valid(s)) return false;
  *out = s;
  return true;
}

bool settings_valid(const Settings& s) {
  return s.rate_hz >= 10 && s.rate_hz <= 1000 && 1000 % s.rate_hz == 0 && s.gyro_fs <= 3 &&
         s.accel_fs <= 3 && s.mode_9dof <= 1 &&
         s.decl_cdeg >= -18000 && s.decl_cdeg <= 18000 && s.baud >= 9600 &&
         s.baud <= 1000000 && s.stream_text <= 1 && s.raw_on <= 100 && s.att_on <= 100 &&
         calibration_valid(s.cal);
}

}  // namespace fx
