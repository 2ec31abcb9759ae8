// Cycle benchmark of the filter core on the AVR: runs fx::ahrs_fx_update (9-DOF and 6-DOF)
// and fx::ahrs_fx_angles on the canned samples of bench_samples.h (zeta and distortion
// compensation on, the default settings) and brackets each call with GPIOR0 probe writes,
// (id << 1) | 1 before and id << 1 after, which the emulator counts (docs/emulator.md):
//   id 1 = update, 9-DOF;  id 2 = update, 6-DOF (field invalid);  id 3 = angles;
//   id 4 = update, 9-DOF, with dt alternating between two values, as a board's do (its
//   MPU-9250's clock against the microsecond clock; here 10013 and 10014 us);
//   id 5 = update, 9-DOF, at 1 kHz with the field renewed every tenth sample, as the
//   AK8963's at 100 Hz (the field's unit vector kept for its counts).
// Two passes over the samples, then it sleeps with interrupts off (the emulator stops).
// Build: make -C firmware/bench BOARD=uno; run: python3 firmware/bench/run_bench.py
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>

#include "bench/bench_load.h"
#include "core/ahrs_fx.h"

#define PROBE_START(id) (GPIOR0 = static_cast<uint8_t>(((id) << 1) | 1))
#define PROBE_END(id) (GPIOR0 = static_cast<uint8_t>((id) << 1))

int main() {
  fx::AhrsFxSettings cfg;
  fx::ahrs_fx_default_settings(&cfg);
  fx::AhrsFx f9, f6, f9b, f9k;
  fx::ahrs_fx_init(&f9, &cfg);
  fx::ahrs_fx_init(&f9k, &cfg);
  fx::ahrs_fx_init(&f6, &cfg);
  fx::ahrs_fx_init(&f9b, &cfg);
  fx::ImuRaw raw;
  load_bench_sample(0, &raw);
  fx::ahrs_fx_update(&f9, raw, BENCH_DT_US);
  fx::ahrs_fx_update(&f6, raw, BENCH_DT_US);
  fx::ahrs_fx_update(&f9b, raw, BENCH_DT_US);
  fx::ahrs_fx_update(&f9k, raw, 1000u);
  fx::ImuRaw held = raw;
  int32_t ypr[3];
  volatile int32_t sink = 0;
  for (uint8_t pass = 0; pass < 2; ++pass) {
    for (uint16_t i = 1; i < BENCH_SAMPLES; ++i) {
      load_bench_sample(i, &raw);
      PROBE_START(1);
      fx::ahrs_fx_update(&f9, raw, BENCH_DT_US);
      PROBE_END(1);
      PROBE_START(4);
      fx::ahrs_fx_update(&f9b, raw, BENCH_DT_US + 13u + (i & 1u));
      PROBE_END(4);
      if (i % 10u == 0) {
        held = raw;
      } else {
        for (uint8_t c = 0; c < 3; ++c) {
          held.gyro[c] = raw.gyro[c];
          held.accel[c] = raw.accel[c];
        }
      }
      PROBE_START(5);
      fx::ahrs_fx_update(&f9k, held, 1000u);
      PROBE_END(5);
      raw.mag_valid = false;
      PROBE_START(2);
      fx::ahrs_fx_update(&f6, raw, BENCH_DT_US);
      PROBE_END(2);
      PROBE_START(3);
      fx::ahrs_fx_angles(&f9, ypr);
      PROBE_END(3);
      sink = ypr[0] + ypr[1] + ypr[2];
    }
  }
  (void)sink;
  cli();
  sleep_enable();
  for (;;) sleep_cpu();
}
