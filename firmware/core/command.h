// Line commands (docs/protocol.md, "Commands"): parses one line, applies it to the settings
// and says what the application has to do next. Portable, so the host tests every command
// and every malformed line through the twin library.
#pragma once
#include <stdint.h>

#include "settings.h"

namespace fx {

constexpr uint8_t kMaxCommandLine = 48;
constexpr uint8_t kMaxReplyText = 88;

// What the application does after a command was accepted.
enum class CommandAction : uint8_t {
  kNone = 0,
  kIdentify,        // answer with the banner (OK fixahrs <version> <board> <imu>)
  kSendConfig,      // send a CONFIG frame and the settings
  kReconfigure,     // sensor rate or range changed: reconfigure the MPU-9250
  kFilterChanged,   // beta, zeta, declination or mode changed
  kOutputChanged,   // stream format or message selection changed
  kCalibrationChanged,  // a calibration value changed
  kSave,            // write the settings to EEPROM (the previous image kept as backup)
  kRestore,         // load the backup image (the settings saved before the last save)
  kDefaults,        // settings were reset to defaults: reconfigure everything
  kReset,           // reboot once the answer is out
};

struct CommandResult {
  bool ok;
  CommandAction action;
  char text[kMaxReplyText + 1];  // "OK ..." / "ERR <reason>", NUL-terminated
};

// Parses `line` (n bytes, no line ending) and applies it to *s. A rejected line leaves *s
// exactly as it was.
CommandResult command_execute(const char* line, uint8_t n, Settings* s);

// Settings as `key=value` pairs for `get config` (at most kMaxReplyText - 3 characters).
uint8_t settings_describe(const Settings& s, char* out, uint8_t cap);

// v / 10^decimals in decimal with exactly `decimals` digits after the point ("-0.05"; no
// point when decimals is 0), not NUL-terminated; returns the length. The one decimal
// formatter of the firmware: command replies and the text stream share it. Repeated
// subtraction of powers of ten, no 32-bit division (an AVR has no divide instruction).
constexpr uint8_t kMaxFixedText = 12;  // "-2147483648" and a point
uint8_t format_fixed(int32_t v, uint8_t decimals, char out[kMaxFixedText]);

}  // namespace fx
