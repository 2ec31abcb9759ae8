// One canned sample of bench_samples.h into a raw-sample struct with gyro[3], accel[3],
// mag[3] and mag_valid (fx::ImuRaw, or bench_float.cpp's own): shared by the benchmarks.
#pragma once
#include <avr/pgmspace.h>
#include <stdint.h>
#include <string.h>

#include "bench/bench_samples.h"

template <class Raw>
void load_bench_sample(uint16_t i, Raw* raw) {
  int16_t v[9];
  memcpy_P(v, kBenchSamples[i], sizeof v);
  for (uint8_t j = 0; j < 3; ++j) {
    raw->gyro[j] = v[j];
    raw->accel[j] = v[3 + j];
    raw->mag[j] = v[6 + j];
  }
  raw->mag_valid = true;
}
