// The firmware's main loop: bring the sensors up, read each sample on data-ready, stream it,
// watch for faults (absent or wrong chips, a stuck bus, a chip that reset itself) and
// recover from every one of them without hanging.
#pragma once
#include <stdint.h>

#include "core/ahrs_fx.h"
#include "core/calibration.h"
#include "core/command.h"
#include "core/settings.h"
#include "core/status.h"
#include "drivers/ak8963.h"
#include "drivers/mpu9250.h"
#include "hal/avr/twi.h"
#include "telemetry.h"

namespace fx {

class App {
 public:
  App();
  void run();  // never returns

 private:
  enum class State : uint8_t { kStarting, kRunning, kMpuFailed };

  void start_sensors(uint32_t now_us);
  void start_mag(uint32_t now_us);
  void on_sample(const hal::Twi::Prefetch& pf);
  void handle_sample(const hal::Twi::Prefetch& pf);
  void on_drdy_timeout(uint32_t now_us);
  void on_bus_error(BusResult r, uint32_t now_us);
  void set_fault(Fault f, uint32_t now_us);
  // set_fault(f), then a TEXT line: source_P and what_P, flash strings.
  void report(Fault f, uint32_t now_us, const char* source_P, const char* what_P);
  void send_status(uint32_t now_us);
  void send_config(uint32_t now_us);
  void say(uint32_t now_us, const class Text& t);
  uint16_t flags() const;
  void load_settings();
  void apply_sensor_settings();
  void apply_filter_settings();
  void fuse(uint32_t t_us, ImuRaw& in, const Mpu9250Sample& s, bool raw_due);
  void poll_commands();
  void execute();
  void answer(const CommandResult& r);
  void refuse_line(const char* why_P);

  // App lives once, in static storage (main.cpp), so every member without an initializer
  // starts at zero. With link-time optimisation the AVR reaches each member at its
  // absolute address (lds/sts), so their order costs nothing; reached through a pointer
  // instead, the image is ~670 B larger.
  State state_;  // kStarting
  bool mag_ok_;
  Fault fault_;  // kNone
  uint8_t mag_flags_ = kMagAbsent;
  uint8_t mag_every_;  // (set, as drdy_timeout_us_, by start_sensors() before kRunning)
  uint8_t mag_count_;
  uint8_t check_every_;
  uint8_t check_count_;
  uint8_t raw_count_;
  uint8_t att_count_;
  bool fused_once_;
  bool field_cached_;  // in_.mag is the calibrated mag_ (false: recompute it)
  bool drdy_counted_;  // handled_drdy_ holds a sample read since the reads were armed
  bool settings_from_eeprom_;
  uint8_t line_len_;
  bool line_overflow_;
  bool line_broken_;
  bool line_pending_;  // a whole line waits for room for its reply
  bool reconfigure_pending_;
  bool reset_since_status_;  // sticky since the previous STATUS
  uint16_t reconfigs_;
  uint16_t rx_overflows_seen_;
  uint16_t recoveries_at_status_;  // sticky since the previous STATUS

  uint16_t handled_drdy_;  // (the data-ready count is 16-bit: hal/avr/drdy.cpp)
  uint32_t last_sample_us_;
  uint32_t last_status_us_;
  uint32_t last_retry_us_;
  uint32_t last_mag_retry_us_;
  uint32_t busy_us_;
  uint32_t drdy_timeout_us_;
  uint32_t last_fused_us_;
  uint32_t dropped_;
  uint32_t dropped_at_status_;  // sticky since the previous STATUS

  Settings settings_;
  Mpu9250Config mpu_config_;
  Ak8963Sample mag_;
  // The filter's input; its field is mag_ adjusted (ASA), calibrated, in body axes
  ImuRaw in_;
  CalibrationCounts cal_counts_;
  hal::Twi twi_;
  Mpu9250 mpu_;
  Ak8963 ak_;
  Telemetry tm_;
  char line_[kMaxCommandLine];
  AhrsFx ahrs_;
};

}  // namespace fx
