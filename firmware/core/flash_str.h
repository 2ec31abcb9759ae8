// Constant strings and tables that stay in flash on the AVR. On the Uno every string literal
// and const table would otherwise be copied into its 2 KB of RAM at boot. Portable: on the
// host these are plain constants. The macros are avr-libc's PSTR and PROGMEM ideas, spelled
// out so core/ needs no <avr/...>.
#pragma once
#include <stddef.h>
#include <stdint.h>

#if defined(__AVR__)
#define FX_PROGMEM __attribute__((__progmem__))
#define FX_PSTR(s)                                                           \
  (__extension__({                                                           \
    static const char fx_pstr_[] __attribute__((__progmem__)) = (s);         \
    &fx_pstr_[0];                                                            \
  }))
namespace fx {
inline char flash_char(const char* p) {
  char c;
  __asm__("lpm %0, Z" : "=r"(c) : "z"(p));
  return c;
}
}  // namespace fx
#else
#define FX_PROGMEM
#define FX_PSTR(s) (s)
namespace fx {
inline char flash_char(const char* p) { return *p; }
}  // namespace fx
#endif

namespace fx {
// n bytes of a FX_PROGMEM object into RAM (avr-libc's memcpy_P).
inline void flash_copy(void* dst, const void* src, size_t n) {
  char* d = static_cast<char*>(dst);
  const char* s = static_cast<const char*>(src);
  while (n--) *d++ = flash_char(s++);
}
}  // namespace fx
