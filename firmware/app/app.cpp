#include "app.h"

#include <avr/interrupt.h>
#include <avr/sleep.h>

#include "drivers/ak8963_regs.h"
#include "drivers/mpu9250_regs.h"
#include "core/axes.h"
#include "hal/avr/board.h"
#include "hal/avr/clock.h"
#include "hal/avr/drdy.h"
#include "hal/avr/persist.h"
#include "hal/avr/uart.h"
#include "text.h"

namespace fx {

namespace {
constexpr uint32_t kStatusPeriodUs = 1000000;
constexpr uint32_t kRetryPeriodUs = 1000000;
constexpr uint32_t kMagRetryPeriodUs = 5000000;
// Data-ready missing this long means the chip stopped or reset: 100 ms, or five sample
// periods if longer (a replayed recording may have gaps of tens of milliseconds).
constexpr uint32_t kDrdyTimeoutMinUs = 100000;
// Cycle probes of the running firmware (docs/emulator.md): one filter update, one sample
// from data-ready to the last frame queued (bus reads, calibration, filter, telemetry).
constexpr uint8_t kProbeUpdate = 10;
constexpr uint8_t kProbeSample = 11;
constexpr uint32_t kTwiHz = 400000;         // MPU-9250 fast mode (PS 7.3)
// A command line runs only while the transmit buffer has room for its reply and one
// sample's RAW and ATTITUDE frames: a burst of commands waits instead of crowding
// telemetry out of the line.
constexpr uint16_t kReplyRoom = kMaxWire + 72;
bool reply_fits() { return hal::uart_tx_free() >= kReplyRoom; }
// The TEXT lines' sources and a message two of them share, each stored once.
const char kMpuName[] PROGMEM = "mpu9250: ";
const char kAkName[] PROGMEM = "ak8963: ";
const char kI2cName[] PROGMEM = "i2c: ";
const char kStoppedAnswering[] PROGMEM = "stopped answering";
}  // namespace

App::App() : mpu_(mpu9250::kAddressAd0Low) {}

void App::say(uint32_t now_us, const Text& t) { tm_.text(now_us, t.data(), t.size()); }

uint16_t App::flags() const {
  uint16_t f = 0;
  if (state_ == State::kStarting) f |= kFlagInitialising;
  if (state_ == State::kMpuFailed) f |= kFlagMpuFault;
  if (state_ != State::kStarting) {
    if (!mag_ok_) f |= kFlagMagFault;
    if (mag_flags_ & (kMagHofl | kMagAbsent)) f |= kFlagMagInvalid;
  }
  if (dropped_ != dropped_at_status_) f |= kFlagOverrun;
  if (twi_.recoveries() != recoveries_at_status_) f |= kFlagBusRecovery;
  if (reset_since_status_) f |= kFlagSensorReset;
  if (!settings_from_eeprom_) f |= kFlagEepromDefaults;
  if (mpu_.kind() == ImuKind::kMpu9255) f |= kFlagMpu9255;
  return f;
}

void App::send_status(uint32_t now_us) {
  const uint32_t elapsed = now_us - last_status_us_;
  StatusReport r;
  r.flags = flags();
  r.dropped = dropped_;
  r.twi_errors = twi_.errors();
  r.recoveries = twi_.recoveries();
  r.reconfigs = reconfigs_;
  // Once a second, so the one division here costs nothing that matters.
  // busy <= elapsed, a second or so: busy * 1000 fits a uint32 up to 71 minutes.
  r.cpu_permille = elapsed ? static_cast<uint16_t>(busy_us_ * 1000UL / elapsed) : 0;
  r.fault = static_cast<uint8_t>(fault_);
  r.stack_free = hal::stack_free();
  busy_us_ = 0;
  last_status_us_ = now_us;
  dropped_at_status_ = dropped_;
  recoveries_at_status_ = twi_.recoveries();
  reset_since_status_ = false;
  tm_.status(now_us, r);
}

void App::send_config(uint32_t now_us) {
  ConfigReport r;
  r.whoami = mpu_.who_am_i();
  r.rate_hz = settings_.rate_hz;
  r.smplrt_div = mpu_config_.smplrt_div;
  r.dlpf_cfg = mpu_config_.dlpf_cfg;
  r.gyro_fs = mpu_config_.gyro_fs;
  r.accel_fs = mpu_config_.accel_fs;
  r.ak_cntl1 = mag_ok_ ? ak_.cntl1() : 0;
  for (uint8_t i = 0; i < 3; ++i) r.asa[i] = ak_.asa()[i];
  tm_.config(now_us, r);
}

void App::set_fault(Fault f, uint32_t now_us) {
  if (f == fault_) return;
  fault_ = f;
  send_status(now_us);  // a change of fault is reported at once
}

void App::report(Fault f, uint32_t now_us, const char* source_P, const char* what_P) {
  Text t;
  t.str_P(source_P).str_P(what_P);
  set_fault(f, now_us);
  say(now_us, t);
}

void App::start_mag(uint32_t now_us) {
  last_mag_retry_us_ = now_us;
  const SensorError e = ak_.configure();
  field_cached_ = false;  // the sensitivity adjustment (ASA) is read again
  mag_ok_ = (e == SensorError::kNone);
  mag_flags_ = kMagAbsent;
  if (mag_ok_) return;
  if (e == SensorError::kWrongId) {
    report(Fault::kAkWia, now_us, kAkName, PSTR("wrong WIA, expected 0x48"));
  } else {
    report(Fault::kAkNack, now_us, kAkName, PSTR("no answer at 0x0c (bypass on?)"));
  }
}

void App::start_sensors(uint32_t now_us) {
  last_retry_us_ = now_us;
  twi_.disarm();  // no sample reads while the chip is reset and configured
  const SensorError e = mpu_.configure(mpu_config_);
  if (e != SensorError::kNone) {
    state_ = State::kMpuFailed;
    Text t;
    t.str_P(kMpuName);
    Fault f;
    switch (e) {
      case SensorError::kNack:
        t.str_P(PSTR("no answer at ")).hex(mpu_.address());
        f = Fault::kMpuNack;
        break;
      case SensorError::kWrongId:
        t.str_P(PSTR("WHO_AM_I ")).hex(mpu_.who_am_i()).str_P(PSTR(", expected 0x71 or 0x73"));
        f = Fault::kMpuWhoAmI;
        break;
      case SensorError::kVerify:
        t.str_P(PSTR("configuration read-back differs"));
        f = Fault::kVerify;
        break;
      default:
        t.str_P(PSTR("bus error during configuration"));
        f = Fault::kBusTimeout;
        break;
    }
    set_fault(f, now_us);
    say(now_us, t);
    return;
  }
  start_mag(now_us);
  mag_every_ = static_cast<uint8_t>((settings_.rate_hz + 99) / 100);  // AK8963 runs at 100 Hz
  check_every_ = static_cast<uint8_t>(settings_.rate_hz >= 20 ? settings_.rate_hz / 10 : 1);
  drdy_timeout_us_ = 5000000UL / settings_.rate_hz;
  if (drdy_timeout_us_ < kDrdyTimeoutMinUs) drdy_timeout_us_ = kDrdyTimeoutMinUs;
  state_ = State::kRunning;
  // Missed samples count from the first one read: a data-ready that comes while the reads
  // are being armed starts none, and is no sample the running board lost.
  drdy_counted_ = false;
  // From here each data-ready starts the sample's burst read itself (hal/avr/twi.h), the
  // field's with it when asked.
  twi_.arm(mpu_.address(), mpu9250::ACCEL_XOUT_H, mpu9250::kSampleBytes);
  twi_.arm_second(ak8963::kAddress, ak8963::ST1, ak8963::kReadBytes);
  mag_count_ = 0;
  if (mag_ok_) twi_.chain_next();
  last_sample_us_ = hal::micros();
  if (mag_ok_) set_fault(Fault::kNone, now_us);  // a missing AK8963 stays reported
  if (mpu_.kind() == ImuKind::kMpu9255) {
    Text t;
    say(now_us, t.str_P(PSTR("imu: MPU-9255 (WHO_AM_I 0x73)")));
  }
  send_config(hal::micros());
}

void App::on_bus_error(BusResult r, uint32_t now_us) {
  if (r == BusResult::kTimeout) {
    report(Fault::kBusTimeout, now_us, kI2cName, PSTR("transfer timed out; bus recovered"));
  } else if (r == BusResult::kNackAddress) {
    report(Fault::kMpuNack, now_us, kMpuName, kStoppedAnswering);
  } else {
    report(Fault::kBusTimeout, now_us, kI2cName, PSTR("bus error"));
  }
}

void App::on_sample(const hal::Twi::Prefetch& pf) {
  hal::probe_begin(kProbeSample);
  handle_sample(pf);
  hal::probe_end(kProbeSample);
}

void App::handle_sample(const hal::Twi::Prefetch& pf) {
  // What the read brought, taken before release() hands its buffer to the next kick.
  const uint32_t t_us = pf.drdy_t_us;
  const BusResult r = pf.result;
  const bool second = pf.second;
  const BusResult r2 = pf.second_result();
  Mpu9250Sample s;  // the counts as read, for RAW frames and text lines
  ImuRaw& in = in_;
  if (r == BusResult::kOk) {
    // Chip-axis counts -> calibrated -> body axes (docs/frames.md), straight from the bytes
    if (settings_.raw_on) Mpu9250::parse_sample(pf.bytes, &s);
    calibration_apply_body(settings_.cal, cal_counts_, pf.bytes + mpu9250::kSampleAccelAt,
                           pf.bytes + mpu9250::kSampleGyroAt, in.accel, in.gyro);
    if (second && r2 == BusResult::kOk) Ak8963::parse(pf.bytes_2, &mag_);
  }
  twi_.release();  // the next data-ready may read from here on
  if (r != BusResult::kOk) {
    ++dropped_;
    on_bus_error(r, hal::micros());
    return;
  }
  // The field comes with the sample read after its request: every mag_every_-th sample
  // (the AK8963 runs at 100 Hz), through the same background transaction (twi.h).
  if (second) {
    if (r2 == BusResult::kOk) {  // (mag_ parsed above)
      field_cached_ = false;
      mag_flags_ = 0;
      if (mag_.st1 & ak8963::kDrdy) mag_flags_ |= kMagNew;
      if (mag_.st1 & ak8963::kDor) mag_flags_ |= kMagDor;
      if (mag_.st2 & ak8963::kHofl) mag_flags_ |= kMagHofl;
    } else {
      mag_flags_ = kMagAbsent;
      const uint32_t now = hal::micros();
      if (r2 == BusResult::kNackAddress) {
        mag_ok_ = false;  // 6-DOF from here; run() retries start_mag() every five seconds
        last_mag_retry_us_ = now;
        report(Fault::kAkNack, now, kAkName, kStoppedAnswering);
      } else {
        on_bus_error(r2, now);
      }
    }
  } else if (!mag_ok_) {
    mag_flags_ = kMagAbsent;
  } else {
    mag_flags_ &= static_cast<uint8_t>(~kMagNew);  // not read this time: nothing new
  }
  if (mag_ok_ && ++mag_count_ >= mag_every_) {
    mag_count_ = 0;
    twi_.chain_next();
  }
  // Per-message rates: RAW every raw_on-th sample, ATTITUDE every att_on-th (0 = off).
  const bool raw_due = settings_.raw_on && ++raw_count_ >= settings_.raw_on;
  if (raw_due) raw_count_ = 0;
  if (raw_due && !tm_.text_mode()) tm_.raw(t_us, s, mag_, mag_flags_);
  if (raw_due && tm_.text_mode() && !settings_.att_on) tm_.text_sample(nullptr, &s, mag_);
  fuse(t_us, in, s, raw_due);
  last_sample_us_ = t_us;
  if (fault_ == Fault::kBusTimeout || fault_ == Fault::kDrdyTimeout) {
    set_fault(Fault::kNone, hal::micros());  // samples flow again
  }
  // ArduPilot-style checked registers: one configuration register a tenth of a second.
  // It keeps off samples that sent an ATTITUDE frame, when there are others, so that at
  // high rates the longest sample carries one of the two, not both.
  const bool att_sent = settings_.att_on > 1 && att_count_ == 0;
  if (++check_count_ >= check_every_ && !att_sent) {
    check_count_ = 0;
    if (mpu_.check_next() == SensorError::kVerify) on_drdy_timeout(hal::micros());
  }
}

void App::on_drdy_timeout(uint32_t now_us) {
  // No data-ready, or a register lost its value: find out whether the chip reset itself.
  SensorError e = mpu_.probe();
  bool reset = false;
  if (e == SensorError::kNone) {
    for (uint8_t i = 0; i < 12 && e == SensorError::kNone; ++i) e = mpu_.check_next();
    reset = (e == SensorError::kVerify);
  }
  if (reset) {
    report(Fault::kSensorReset, now_us, kMpuName, PSTR("found reset; reconfiguring"));
    reset_since_status_ = true;  // (after that change's STATUS, as the next one's flag)
  } else {
    report(Fault::kDrdyTimeout, now_us, kMpuName, PSTR("data-ready stopped; reconfiguring"));
  }
  ++reconfigs_;
  start_sensors(now_us);
}

void App::load_settings() {
  uint8_t image[kSettingsImage];
  hal::eeprom_load(hal::kSlotCurrent, image, sizeof(image));
  settings_from_eeprom_ = settings_decode(image, &settings_);
  if (!settings_from_eeprom_) settings_ = Settings();
  apply_sensor_settings();
}

void App::apply_sensor_settings() {
  mpu_config_.smplrt_div = smplrt_div_for(settings_.rate_hz);
  mpu_config_.gyro_fs = settings_.gyro_fs;
  mpu_config_.accel_fs = settings_.accel_fs;
  // DLPF below the Nyquist frequency of the output rate (RM register 26 table):
  // 184 Hz from 500 Hz up, 92 Hz at 200-250 Hz, 41 Hz at 100 Hz, 20 Hz below.
  const uint16_t r = settings_.rate_hz;
  const uint8_t dlpf = r >= 500 ? 1 : r >= 200 ? 2 : r >= 100 ? 3 : 4;
  mpu_config_.dlpf_cfg = dlpf;
  mpu_config_.accel_dlpf = dlpf;
  apply_filter_settings();
}

void App::apply_filter_settings() {
  AhrsFxSettings c;
  ahrs_fx_default_settings(&c);
  c.gyro_fs = settings_.gyro_fs;
  c.accel_fs = settings_.accel_fs;
  c.beta_q16 = settings_.beta_q16;
  c.zeta_q24 = settings_.zeta_q24;
  // 0.01 deg -> deg Q16.16
  c.declination_deg_q16 = static_cast<int32_t>(
      (static_cast<int32_t>(settings_.decl_cdeg) * 65536L + (settings_.decl_cdeg >= 0 ? 50 : -50)) / 100);
  // Gains and declination take effect at once; a new range re-aligns the filter.
  ahrs_fx_init(&ahrs_, &c);
  fused_once_ = false;
  calibration_prepare(settings_.cal, settings_.gyro_fs, settings_.accel_fs, &cal_counts_);
  field_cached_ = false;
}

// in's accelerometer and gyro (handle_sample) with the field (kept in in_ from one sample to
// the next: it changes one sample in ten at 1 kHz), then one filter update.
void App::fuse(uint32_t t_us, ImuRaw& in, const Mpu9250Sample& s, bool raw_due) {
  if (!field_cached_) {  // a new field (at 1 kHz, one sample in ten), ASA or calibration
    const Vec3i16 ak = {mag_.field[0], mag_.field[1], mag_.field[2]};
    const Vec3i16 mc = ak8963_to_chip(ak8963_adjust(ak, ak_.asa()));
    int16_t* const m = in.mag;
    m[0] = mc.x;
    m[1] = mc.y;
    m[2] = mc.z;
    calibration_apply_field(settings_.cal, cal_counts_, m);
    chip_to_body_in_place(m);
    field_cached_ = true;
  }
  in.mag_valid = settings_.mode_9dof && mag_ok_ && !(mag_flags_ & (kMagHofl | kMagAbsent));
  const uint32_t dt_us = fused_once_ ? t_us - last_fused_us_ : 0;
  last_fused_us_ = t_us;
  fused_once_ = true;
  hal::probe_begin(kProbeUpdate);
  const uint8_t flags = ahrs_fx_update(&ahrs_, in, dt_us);
  hal::probe_end(kProbeUpdate);
  if (!settings_.att_on || ++att_count_ < settings_.att_on) return;
  att_count_ = 0;
  int32_t ypr[3];
  ahrs_fx_angles(&ahrs_, ypr);
  if (tm_.text_mode()) {
    tm_.text_sample(ypr, raw_due ? &s : nullptr, mag_);
  } else {
    tm_.attitude(t_us, ahrs_.q_q30, ypr, flags);
  }
}

void App::answer(const CommandResult& r) {
  uint8_t n = 0;
  while (r.text[n]) ++n;
  tm_.reply(hal::micros(), r.ok, reinterpret_cast<const uint8_t*>(r.text), n);
}

void App::execute() {
  CommandResult r = command_execute(line_, line_len_, &settings_);
  switch (r.action) {
    case CommandAction::kIdentify: {
      Text t;
      t.str_P(PSTR("OK fixahrs 0.1 " FX_BOARD_NAME " "));
      t.str_P(mpu_.kind() == ImuKind::kMpu9255 ? PSTR("mpu9255") : PSTR("mpu9250"));
      tm_.reply(hal::micros(), true, t.data(), t.size());
      return;
    }
    case CommandAction::kSendConfig:
      send_config(hal::micros());
      break;
    case CommandAction::kSave: {
      // The image saved before stays one step behind, for `restore`.
      uint8_t image[kSettingsImage];
      Settings previous;
      hal::eeprom_load(hal::kSlotCurrent, image, sizeof(image));
      if (settings_decode(image, &previous)) hal::eeprom_store(hal::kSlotBackup, image, sizeof(image));
      settings_encode(settings_, image);
      hal::eeprom_store(hal::kSlotCurrent, image, sizeof(image));
      settings_from_eeprom_ = true;
      break;
    }
    case CommandAction::kRestore: {
      uint8_t image[kSettingsImage];
      hal::eeprom_load(hal::kSlotBackup, image, sizeof(image));
      if (!settings_decode(image, &settings_)) {
        refuse_line(PSTR("no valid backup saved"));
        return;
      }
      r.action = CommandAction::kDefaults;  // everything may have changed: apply it all
      break;
    }
    case CommandAction::kReset:
      answer(r);
      while (hal::uart_tx_free() < hal::kUartTxBuffer - 1) {
      }  // let the answer leave before the reboot
      hal::reboot();
    default:
      break;
  }
  answer(r);
  if (r.action == CommandAction::kFilterChanged ||
      r.action == CommandAction::kCalibrationChanged) {
    apply_filter_settings();
  }
  if (r.action == CommandAction::kReconfigure || r.action == CommandAction::kDefaults) {
    reconfigure_pending_ = true;  // from the main loop, with this frame's stack unwound
  }
  tm_.set_text_mode(settings_.stream_text != 0);
}

void App::refuse_line(const char* why_P) {
  Text t;
  t.str_P(PSTR("ERR ")).str_P(why_P);
  tm_.reply(hal::micros(), false, t.data(), t.size());
}

void App::poll_commands() {
  for (;;) {
    if (line_pending_) {
      // The reply waits for room (kReplyRoom); the bytes after the line wait in the
      // receive buffer, but for the carriage returns a host paces itself with.
      hal::uart_rx_skip('\r');
      if (!reply_fits()) return;
      line_pending_ = false;
      if (line_broken_) {
        refuse_line(PSTR("input lost (receive buffer full)"));
      } else if (line_overflow_) {
        refuse_line(PSTR("line too long"));
      } else if (line_len_ > 0) {
        execute();
      }
      line_len_ = 0;
      line_overflow_ = false;
      line_broken_ = false;
    }
    if (!hal::uart_rx_available()) return;  // (as a rule: nothing received)
    // Bytes lost to a full receive buffer break the line they fell in: it must not run as
    // some other, shorter command. (A buffer that overflowed holds bytes: the check above
    // lets it through.)
    const uint16_t overflows = hal::uart_rx_overflows();
    if (overflows != rx_overflows_seen_) {
      rx_overflows_seen_ = overflows;
      line_broken_ = true;
    }
    const int16_t c = hal::uart_read();
    if (c < 0) return;
    if (c == '\r') continue;
    if (c == '\n') {
      line_pending_ = true;
      continue;
    }
    if (line_len_ < kMaxCommandLine) {
      line_[line_len_++] = static_cast<char>(c);
    } else {
      line_overflow_ = true;  // keep reading to the end of the line, then refuse it
    }
  }
}

void App::run() {
  hal::clock_init();  // first: sample timestamps count from reset
  load_settings();
  tm_.set_text_mode(settings_.stream_text != 0);
  hal::uart_init(settings_.baud);
  twi_.init(kTwiHz);
  hal::drdy_init();
  set_sleep_mode(SLEEP_MODE_IDLE);
  sleep_enable();  // for good: the main loop sleeps (below), and so do the bus waits (twi.cpp)
  sei();

  uint32_t now = hal::micros();
  {
    Text t;
    say(now, t.str_P(PSTR("fixahrs 0.1 " FX_BOARD_NAME)));
  }
  send_status(now);
  start_sensors(now);

  uint32_t wake_us = hal::micros();
  for (;;) {
    const hal::Twi::Prefetch* const pf = state_ == State::kRunning ? twi_.collect() : nullptr;
    const bool sampled = pf != nullptr;
    if (sampled) {
      // data-ready interrupts whose sample was never read (both buffers were full)
      const uint16_t next = static_cast<uint16_t>(handled_drdy_ + 1);
      if (drdy_counted_ && pf->drdy_count != next) {
        dropped_ += static_cast<uint16_t>(pf->drdy_count - next);  // (the counts are modulo 2^16)
      }
      drdy_counted_ = true;
      handled_drdy_ = pf->drdy_count;
      on_sample(*pf);
    }
    now = hal::micros();
    // (just after a sample the data-ready timeout, five periods at least, cannot be due)
    if (!sampled && state_ == State::kRunning && now - last_sample_us_ > drdy_timeout_us_) {
      on_drdy_timeout(now);
    }
    if (state_ == State::kMpuFailed && now - last_retry_us_ >= kRetryPeriodUs) start_sensors(now);
    if (state_ == State::kRunning && !mag_ok_ && now - last_mag_retry_us_ >= kMagRetryPeriodUs) {
      start_mag(now);
    }
    if (now - last_status_us_ >= kStatusPeriodUs) send_status(now);
    poll_commands();
    if (reconfigure_pending_) {
      reconfigure_pending_ = false;
      apply_sensor_settings();
      ++reconfigs_;
      start_sensors(hal::micros());
    }

    hal::stack_scan_step();  // STATUS's stack_free, a few bytes an iteration
    busy_us_ += hal::micros() - wake_us;
    // Sleep until there is work: the wake flag (clock.h: a sample's bytes to collect or a
    // read to start, a received byte, a timer overflow, at most 33 ms away, for the
    // timeouts, a read past its budget and STATUS), or room for the reply of a line that
    // waits for it. Other interrupts (a sample's bus bytes, the data-ready that starts its
    // read, the UART sending; ~20 a sample at 1 kHz) only put the CPU back to sleep. The
    // check runs with interrupts off, so it is a few loads (it holds the next data-ready's
    // timestamp back). poll_commands() has read every received byte unless its line waits
    // for room, which the second condition watches (only this loop sets line_pending_).
    //
    // SE stays set (hal/avr/twi.cpp's bus waits sleep too). sei's next instruction, SLEEP, runs
    // before any pending interrupt, which then wakes the CPU at once. The instruction after
    // SLEEP must not be cli: simavr does not sleep while an interrupt is pending, and with
    // "sei; sleep; cli" it never services it (the emulated board spins awake;
    // docs/emulator.md).
    cli();
    if (line_pending_) {
      while (!hal::g_wake && !reply_fits()) {
        __asm__ __volatile__("sei\n\tsleep\n\tnop" ::: "memory");
        cli();
      }
    } else {
      // the flag alone, 9 cycles a wake (~25 wakes a sample at 1 kHz; avr-gcc's layout of
      // the loop above took 15)
      __asm__ __volatile__(
          "1: cli\n\t"
          "lds  __tmp_reg__, %[wake]\n\t"
          "tst  __tmp_reg__\n\t"
          "brne 2f\n\t"
          "sei\n\t"
          "sleep\n\t"
          "rjmp 1b\n"
          "2:"
          :
          : [wake] "i"(&hal::g_wake)
          : "memory");
    }
    hal::g_wake = 0;
    wake_us = hal::clock_us_irq_off();  // (interrupts are off: no SREG saved around it)
    sei();
  }
}

}  // namespace fx
