// A tiny line builder for TEXT messages: strings, hex bytes and decimals, no printf (printf would cost
// the Uno about 1.5 KB of flash). Fixed strings come from flash (PSTR), not the Uno's 2 KB RAM.
#pragma once
#include <avr/pgmspace.h>
#include <stdint.h>

#include "core/command.h"

namespace fx {

class Text {
 public:
  Text& str_P(const char* pgm) {
    char c;
    while ((c = static_cast<char>(pgm_read_byte(pgm++))) && n_ < kMax) buf_[n_++] = c;
    return *this;
  }
  Text& hex(uint8_t v) {
    chr('0').chr('x');
    for (uint8_t i = 0; i < 2; ++i, v = static_cast<uint8_t>(v << 4)) {
      const uint8_t d = v >> 4;
      chr(static_cast<char>(d < 10 ? '0' + d : 'a' - 10 + d));
    }
    return *this;
  }
  Text& dec(int32_t v) { return fixed(v, 0); }
  // value / 100 with two decimals: angles in 0.01 deg.
  Text& centi(int32_t v) { return fixed(v, 2); }
  Text& chr(char c) {
    if (n_ < kMax) buf_[n_++] = static_cast<uint8_t>(c);
    return *this;
  }
  Text& bytes(const uint8_t* s, uint8_t n) {
    for (uint8_t i = 0; i < n; ++i) chr(static_cast<char>(s[i]));
    return *this;
  }
  // value / 10^decimals (core/command.h's formatter, shared with the command replies).
  Text& fixed(int32_t v, uint8_t decimals) {
    char d[kMaxFixedText];
    const uint8_t k = format_fixed(v, decimals, d);
    for (uint8_t i = 0; i < k; ++i) chr(d[i]);
    return *this;
  }
  // Ends the text with a newline (the one byte kept for it) for the text stream.
  void newline() { buf_[n_++] = '\n'; }
  const uint8_t* data() const { return buf_; }
  uint8_t size() const { return n_; }

  static constexpr uint8_t kMax = 96;  // a text-stream sample line fits

 private:
  uint8_t n_ = 0;  // first: within reach of a two-byte ldd/std, wherever the Text lies
  uint8_t buf_[kMax + 1];
};

}  // namespace fx
