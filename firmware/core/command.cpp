#include "command.h"

#include <stddef.h>

#include "flash_str.h"

namespace fx {

namespace {

// Each helper is called from several commands: out of line, the Uno keeps one copy.
#define FX_NOINLINE __attribute__((noinline))

// Every word the parser knows, in one flash list, so a word that several commands share
// ("gyro", "accel", "cal") is stored and compared by one piece of code. NUL-separated, an
// empty word ends it; the enum follows its order (the static_assert below counts).
constexpr char kWords[] FX_PROGMEM =
    "id\0get\0set\0cal\0restore\0stream\0raw\0att\0save\0defaults\0reset\0"
    "config\0binary\0text\0on\0off\0" "9dof\0" "6dof\0"
    "mode\0rate\0beta\0zeta\0decl\0raw-div\0att-div\0baud\0gyro\0accel\0"
    "mag\0gsens-row\0accel-row\0mag-row\0clear\0";
enum Word : uint8_t {
  kId, kGet, kSet, kCal, kRestore, kStream, kRaw, kAtt, kSave, kDefaults, kReset,
  kConfig, kBinary, kText, kOn, kOff, k9dof, k6dof,
  // `set` keys: mode, then the numeric ones in kSetNumbers' order
  kMode, kRate, kBeta, kZeta, kDecl, kRawDiv, kAttDiv, kBaud, kGyro, kAccel,
  // `cal` and `get cal` keys: gyro and accel (above), then these
  kMag, kGsensRow, kAccelRow, kMagRow, kClear,
  kNoWord,
};

constexpr const char* after_word(const char* p) { return *p ? after_word(p + 1) : p + 1; }
constexpr uint8_t count_words(const char* p) { return *p ? 1 + count_words(after_word(p)) : 0; }
static_assert(count_words(kWords) == kNoWord, "kWords and enum Word differ");

// Error texts of `set`, one per key from kMode to kAccel (att-div shares raw-div's).
const char kSetErrors[] FX_PROGMEM =
    "mode: 9dof or 6dof\0"
    "rate: 10..1000 Hz dividing 1000\0"
    "beta: 0..0.99999 rad/s\0"
    "zeta: 0..0.0039062 rad/s^2\0"
    "decl: -180..180 deg\0"
    "div: 0..100 samples\0"
    "baud: 9600..1000000\0"
    "gyro: 250, 500, 1000 or 2000 dps\0"
    "accel: 2, 4, 8 or 16 g";

// How each numeric `set` value parses: decimals kept, and its range. Only decl takes a
// sign; the unsigned values have no lower bound to check (kNoLow).
struct NumberSpec {
  uint8_t decimals;
  int32_t lo, hi;
};
constexpr int32_t kNoLow = -0x7FFFFFFF - 1;
const NumberSpec kSetNumbers[] FX_PROGMEM = {
    {0, 10, 1000},         // rate, Hz (and dividing 1000)
    {5, kNoLow, 99999},    // beta, rad/s
    {7, kNoLow, 39062},    // zeta, rad/s^2
    {2, -18000, 18000},    // decl, 0.01 deg
    {0, kNoLow, 100},      // raw-div
    {0, kNoLow, 100},      // att-div
    {0, 9600, 1000000},    // baud
    {4, kNoLow, 0x7FFFFFFF},  // gyro, dps: one of kFullScale's
    {4, kNoLow, 0x7FFFFFFF},  // accel, g: one of kFullScale's
};

// Full-scale values by register code: gyro dps (0..3), then accel g (4..7).
const uint16_t kFullScale[8] FX_PROGMEM = {250, 500, 1000, 2000, 2, 4, 8, 16};

FX_NOINLINE uint16_t full_scale(uint8_t i) {
  uint16_t v;
  flash_copy(&v, &kFullScale[i], sizeof(v));
  return v;
}

// Error texts of `cal`, one per key from kGyro to kClear (mag-row shares accel-row's).
const char kCalErrors[] FX_PROGMEM =
    "cal gyro X Y Z (dps, +-32.767)\0"
    "cal accel X Y Z (g, +-3.2767)\0"
    "cal mag X Y Z (uT, +-327.67)\0"
    "cal gsens-row 0..2 A B C (dps/g, +-1.000)\0"
    "cal accel-row|mag-row 0..2 A B C\0"
    "cal clear takes no arguments";

// Where each `cal` key's three values are in a Calibration seen as its 36 int16 (a row's:
// plus 3 * row), and their decimals, from kGyro to kMagRow. accel-row and mag-row are
// Q1.14 matrix rows.
const uint8_t kCalIndex[6] FX_PROGMEM = {
    offsetof(Calibration, gyro_bias_mdps) / 2,    offsetof(Calibration, accel_offset_e4g) / 2,
    offsetof(Calibration, mag_offset_cut) / 2,    offsetof(Calibration, gyro_gsens_mdps_g) / 2,
    (offsetof(Calibration, accel) + offsetof(Matrix3Q14, m)) / 2,
    (offsetof(Calibration, mag) + offsetof(Matrix3Q14, m)) / 2};
const uint8_t kCalDecimals[6] FX_PROGMEM = {3, 4, 2, 3, 5, 5};
static_assert(sizeof(Calibration) == 36 * sizeof(int16_t), "calibration is 36 int16");

// A flash list's i-th NUL-terminated string.
FX_NOINLINE const char* nth(const char* list, uint8_t i) {
  while (i--) {
    while (flash_char(list++)) {
    }
  }
  return list;
}

// A view of the line being parsed, word by word.
struct Words {
  const char* p;
  const char* end;

  FX_NOINLINE void skip_spaces() {
    while (p < end && (*p == ' ' || *p == '\t')) ++p;
  }
  // The next word as [b, e); false at the end of the line.
  FX_NOINLINE bool next(const char** b, const char** e) {
    skip_spaces();
    if (p >= end) return false;
    *b = p;
    while (p < end && *p != ' ' && *p != '\t') ++p;
    *e = p;
    return true;
  }
  FX_NOINLINE bool done() {
    skip_spaces();
    return p >= end;
  }
};

// `word` is a flash string (FX_PSTR).
FX_NOINLINE bool equals(const char* b, const char* e, const char* word) {
  char c;
  while (b < e && (c = flash_char(word)) != 0) {
    if (*b++ != c) return false;
    ++word;
  }
  return b == e && flash_char(word) == 0;
}

// [b, e) as a Word; kNoWord when it is none of them.
FX_NOINLINE Word lookup(const char* b, const char* e) {
  const char* k = kWords;
  uint8_t i = 0;
  for (; flash_char(k); ++i) {
    if (equals(b, e, k)) break;
    k = nth(k, 1);
  }
  return static_cast<Word>(i);
}

// The next word as a Word: kNoWord at the end of the line too.
FX_NOINLINE Word next_word(Words* w) {
  const char *b, *e;
  return w->next(&b, &e) ? lookup(b, e) : kNoWord;
}

// Decimal with up to `decimals` fractional digits, as an integer scaled by 10^decimals.
// Rejects anything else (signs only where allowed, no exponent, no more digits).
FX_NOINLINE bool parse_fixed(const char* b, const char* e, uint8_t decimals, bool allow_sign, int32_t* out) {
  bool neg = false;
  if (b < e && (*b == '-' || *b == '+')) {
    if (!allow_sign) return false;
    neg = (*b == '-');
    ++b;
  }
  if (b >= e) return false;
  int32_t v = 0;
  uint8_t frac = 0;
  bool dot = false;
  bool digits = false;
  for (; b < e; ++b) {
    if (*b == '.') {
      if (dot) return false;
      dot = true;
      continue;
    }
    if (*b < '0' || *b > '9') return false;
    if (dot && frac == decimals) return false;  // more precision than kept: say so
    if (v > 100000000) return false;            // far out of any range we accept
    v = v * 10 + (*b - '0');
    digits = true;
    if (dot) ++frac;
  }
  if (!digits) return false;
  for (; frac < decimals; ++frac) {
    if (v > 214748364) return false;  // x10 would pass int32: out of any range too
    v *= 10;
  }
  *out = neg ? -v : v;
  return true;
}

// Text being appended to a buffer of `cap` characters; what does not fit is dropped.
struct Out {
  char* p;
  uint8_t n;
  uint8_t cap;

  FX_NOINLINE void chr(char c) {
    if (n < cap) p[n++] = c;
  }
  // `s` is a flash string (FX_PSTR).
  FX_NOINLINE void str(const char* s) {
    char c;
    while ((c = flash_char(s++)) != 0) chr(c);
  }
  FX_NOINLINE void fixed(int32_t v, uint8_t decimals) {
    char d[kMaxFixedText];
    const uint8_t k = format_fixed(v, decimals, d);
    for (uint8_t i = 0; i < k; ++i) chr(d[i]);
  }
};

// `set KEY VALUE`: changes one field of *s, or nothing and says why.
FX_NOINLINE const char* do_set(Words* w, Settings* s, CommandAction* action) {
  const char *kb, *ke, *vb, *ve;
  if (!w->next(&kb, &ke)) return FX_PSTR("set what?");
  if (!w->next(&vb, &ve)) return FX_PSTR("missing value");
  if (!w->done()) return FX_PSTR("too many words");
  const Word k = lookup(kb, ke);
  if (k < kMode || k > kAccel) return FX_PSTR("unknown setting");
  const char* why = nth(kSetErrors, static_cast<uint8_t>(k - kMode - (k > kRawDiv)));
  if (k == kMode) {
    const Word m = lookup(vb, ve);
    if (m != k9dof && m != k6dof) return why;
    s->mode_9dof = (m == k9dof);
    *action = CommandAction::kFilterChanged;
    return nullptr;
  }
  NumberSpec spec;
  flash_copy(&spec, &kSetNumbers[k - kRate], sizeof(spec));
  int32_t v;
  if (!parse_fixed(vb, ve, spec.decimals, k == kDecl, &v) || v < spec.lo || v > spec.hi) {
    return why;
  }
  CommandAction a = CommandAction::kFilterChanged;
  switch (k) {
    case kRate:
      if (1000 % static_cast<uint16_t>(v) != 0) return why;
      s->rate_hz = static_cast<uint16_t>(v);
      a = CommandAction::kReconfigure;
      break;
    case kBeta:
      // Five decimals, stored Q0.16: v * 65536 / 1e5 = v * 2048 / 3125, rounded.
      s->beta_q16 = static_cast<uint16_t>((v * 2048 + 1562) / 3125);
      break;
    case kZeta: {
      // Seven decimals, stored Q0.24: v * 2^24 / 1e7 = v * 131072 / 78125, rounded.
      // In two steps so nothing overflows an int32: v * 512 < 2e7, then the remainder * 256.
      const int32_t z = v * 512;
      s->zeta_q24 = static_cast<uint16_t>((z / 78125) * 256 + ((z % 78125) * 256 + 39062) / 78125);
      break;
    }
    case kDecl:
      s->decl_cdeg = static_cast<int16_t>(v);
      break;
    case kRawDiv:  // per-message rate: every N-th sample, 0 = off
    case kAttDiv:
      (k == kRawDiv ? s->raw_on : s->att_on) = static_cast<uint8_t>(v);
      a = CommandAction::kOutputChanged;
      break;
    case kBaud:
      s->baud = static_cast<uint32_t>(v);
      a = CommandAction::kNone;  // takes effect at the next boot
      break;
    default: {  // gyro, accel: the index of the full-scale value is the register code
      const uint8_t first = (k == kGyro) ? 0 : 4;
      uint8_t code = 0;
      while (v != full_scale(first + code) * 10000L) {
        if (++code == 4) return why;
      }
      (k == kGyro ? s->gyro_fs : s->accel_fs) = code;
      a = CommandAction::kReconfigure;
      break;
    }
  }
  *action = a;
  return nullptr;
}

FX_NOINLINE bool parse_row_index(Words* w, uint8_t* row) {
  const char *b, *e;
  if (!w->next(&b, &e) || e - b != 1 || *b < '0' || *b > '2') return false;
  *row = static_cast<uint8_t>(*b - '0');
  return true;
}

// Where the three values of `cal` key k (kGyro..kMagRow; `row` for the -row keys) are
// among a Calibration's 36 int16.
FX_NOINLINE uint8_t cal_index(Word k, uint8_t row) {
  uint8_t i;
  flash_copy(&i, &kCalIndex[k - kGyro], 1);
  return static_cast<uint8_t>(i + 3 * row);
}

FX_NOINLINE uint8_t cal_decimals(Word k) {
  uint8_t d;
  flash_copy(&d, &kCalDecimals[k - kGyro], 1);
  return d;
}

// "X Y Z" for `cal` key k into out[3], then the end of the line. Matrix rows (accel-row,
// mag-row) have five decimals, in [-2, 2), and are stored in Q1.14 (rounded); the
// g-sensitivity stays within +-kMaxGsensMdpsG, the other values within an int16.
FX_NOINLINE bool parse_values(Words* w, Word k, int16_t out[3]) {
  const bool q14 = (k >= kAccelRow);
  const int32_t hi = q14 ? 199999 : k == kGsensRow ? kMaxGsensMdpsG : 32767;
  const int32_t lo = q14 ? -200000 : -hi;
  for (uint8_t i = 0; i < 3; ++i) {
    const char *b, *e;
    int32_t v;
    if (!w->next(&b, &e) || !parse_fixed(b, e, cal_decimals(k), true, &v) || v > hi || v < lo) {
      return false;
    }
    if (q14) {
      // v * 16384 / 100000 = v * 512 / 3125, rounded half away from zero
      const int32_t num = v * 512;
      v = (num >= 0 ? num + 1562 : num - 1562) / 3125;
    }
    out[i] = static_cast<int16_t>(v);
  }
  return w->done();
}

// `cal KEY ...`: changes s->cal, or nothing and says why.
FX_NOINLINE const char* do_cal(Words* w, Settings* s) {
  const char *kb, *ke;
  if (!w->next(&kb, &ke)) return FX_PSTR("cal what?");
  const Word k = lookup(kb, ke);
  Calibration c = s->cal;
  if (k == kClear) {
    if (!w->done()) return nth(kCalErrors, kClear - kGyro - 1);
    c = Calibration();
  } else if (k >= kGyro && k <= kMagRow) {
    const char* why = nth(kCalErrors, static_cast<uint8_t>(k - kGyro - (k == kMagRow)));
    uint8_t row = 0;
    if (k >= kGsensRow && !parse_row_index(w, &row)) return why;
    if (!parse_values(w, k, reinterpret_cast<int16_t*>(&c) + cal_index(k, row))) return why;
    if (k >= kAccelRow && !matrix_valid(k == kAccelRow ? c.accel : c.mag)) {
      return FX_PSTR("row sum of |m| must stay below 4");
    }
  } else {
    return FX_PSTR("cal gyro|accel|mag|gsens-row|accel-row|mag-row|clear");
  }
  s->cal = c;
  return nullptr;
}

// `get cal KEY [ROW]`: the three values into o.
FX_NOINLINE const char* do_get_cal(Words* w, const Settings& s, Out* o) {
  const char *kb, *ke;
  if (!w->next(&kb, &ke)) return FX_PSTR("get cal what?");
  const Word k = lookup(kb, ke);
  uint8_t row = 0;
  if (k < kGyro || k > kMagRow || (k >= kGsensRow && !parse_row_index(w, &row)) || !w->done()) {
    return FX_PSTR("get cal gyro|accel|mag|gsens-row N|accel-row N|mag-row N");
  }
  const int16_t* v = reinterpret_cast<const int16_t*>(&s.cal) + cal_index(k, row);
  o->chr(' ');
  for (uint8_t i = 0; i < 3; ++i) {
    if (i) o->chr(',');
    int32_t x = v[i];
    if (k >= kAccelRow) {
      // Q1.14 back to five decimals: q * 100000 / 16384 = q * 3125 / 512, rounded.
      const int32_t num = x * 3125;
      x = (num >= 0 ? num + 256 : num - 256) / 512;
    }
    o->fixed(x, cal_decimals(k));
  }
  return nullptr;
}

FX_NOINLINE void describe(const Settings& s, Out* o) {
  o->str(FX_PSTR("rate="));
  o->fixed(s.rate_hz, 0);
  o->str(s.mode_9dof ? FX_PSTR(" 9dof") : FX_PSTR(" 6dof"));
  o->str(FX_PSTR(" beta="));
  o->fixed(static_cast<int32_t>((s.beta_q16 * 3125L + 1024) / 2048), 5);
  o->str(FX_PSTR(" zeta="));
  // zeta_q24 * 78125 / 2^17 without overflow: (z * 625 / 2^10) * 125 / 2^7 keeps 7 digits.
  o->fixed(static_cast<int32_t>(((s.zeta_q24 * 625L + 512) >> 10) * 125 + 64) >> 7, 7);
  o->str(FX_PSTR(" decl="));
  o->fixed(s.decl_cdeg, 2);
  o->str(FX_PSTR(" gyro="));
  o->fixed(full_scale(s.gyro_fs & 3), 0);
  o->str(FX_PSTR(" accel="));
  o->fixed(full_scale(4 + (s.accel_fs & 3)), 0);
}

// The reason " takes no arguments", after the command's own name.
const char kNoArguments[] FX_PROGMEM = " takes no arguments";

// One command (its first word is k) applied to *s: nullptr and the action, or the reason
// it was refused. OK details are appended to o.
FX_NOINLINE const char* dispatch(Word k, Words* w, Settings* s, CommandAction* action, Out* o) {
  switch (k) {
    case kGet: {
      const Word what = next_word(w);
      if (what == kCal) return do_get_cal(w, *s, o);
      if (what != kConfig || !w->done()) return FX_PSTR("get config|cal");
      o->chr(' ');
      describe(*s, o);
      *action = CommandAction::kSendConfig;
      return nullptr;
    }
    case kSet:
      return do_set(w, s, action);
    case kCal:
      *action = CommandAction::kCalibrationChanged;
      return do_cal(w, s);
    case kStream: {
      const Word m = next_word(w);
      if ((m != kBinary && m != kText) || !w->done()) return FX_PSTR("stream binary or text");
      s->stream_text = (m == kText);
      *action = CommandAction::kOutputChanged;
      return nullptr;
    }
    case kRaw:
    case kAtt: {  // on|off for a message selection
      const Word m = next_word(w);
      if ((m != kOn && m != kOff) || !w->done()) return FX_PSTR("on or off");
      (k == kRaw ? s->raw_on : s->att_on) = (m == kOn);
      *action = CommandAction::kOutputChanged;
      return nullptr;
    }
    case kId:
    case kRestore:
    case kSave:
    case kDefaults:
    case kReset: {
      if (!w->done()) return kNoArguments;
      static const CommandAction kActions[] FX_PROGMEM = {
          CommandAction::kIdentify, CommandAction::kNone, CommandAction::kNone,
          CommandAction::kNone, CommandAction::kRestore, CommandAction::kNone,
          CommandAction::kNone, CommandAction::kNone, CommandAction::kSave,
          CommandAction::kDefaults, CommandAction::kReset};
      if (k == kDefaults) *s = Settings();
      flash_copy(action, &kActions[k], 1);
      return nullptr;
    }
    default:
      return FX_PSTR("unknown command");
  }
}

}  // namespace

uint8_t format_fixed(int32_t v, uint8_t decimals, char out[kMaxFixedText]) {
  static const uint32_t kPow10[10] FX_PROGMEM = {1000000000, 100000000, 10000000, 1000000,
                                                 100000,     10000,     1000,     100,
                                                 10,         1};
  uint8_t n = 0;
  uint32_t u = static_cast<uint32_t>(v);
  if (v < 0) {
    out[n++] = '-';
    u = 0u - u;
  }
  bool started = false;
  for (uint8_t i = 0; i < 10; ++i) {
    uint32_t p;
    flash_copy(&p, &kPow10[i], sizeof(p));
    char d = '0';
    while (u >= p) {
      u -= p;
      ++d;
    }
    const uint8_t place = static_cast<uint8_t>(9 - i);  // 0: the last digit
    if (d != '0' || place <= decimals) started = true;
    if (started) out[n++] = d;
    if (place == decimals && decimals) out[n++] = '.';
  }
  return n;
}

uint8_t settings_describe(const Settings& s, char* out, uint8_t cap) {
  Out o{out, 0, cap};
  describe(s, &o);
  return o.n;
}

CommandResult command_execute(const char* line, uint8_t n, Settings* s) {
  CommandResult r;
  r.ok = true;
  r.action = CommandAction::kNone;
  Out o{r.text, 0, kMaxReplyText};
  Words w{line, line + n};
  const char *b, *e;
  const char* why;
  if (!w.next(&b, &e)) {
    why = FX_PSTR("empty line");
  } else {
    why = nullptr;
    for (const char* c = line; c < line + n; ++c) {
      if ((*c < 0x20 || *c > 0x7E) && *c != '\t') why = FX_PSTR("not printable ASCII");
    }
  }
  o.str(FX_PSTR("OK"));
  if (!why) why = dispatch(lookup(b, e), &w, s, &r.action, &o);
  if (why) {
    r.ok = false;
    r.action = CommandAction::kNone;
    o.n = 0;
    o.str(FX_PSTR("ERR "));
    if (why == kNoArguments) {
      while (b < e) o.chr(*b++);
    }
    o.str(why);
  }
  r.text[o.n] = 0;
  return r;
}

}  // namespace fx
