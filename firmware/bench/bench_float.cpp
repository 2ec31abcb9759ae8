// BENCHMARK ONLY, not product code: the float64 reference filter (host/fixahrs/reference.py,
// Madgwick's 2010 report with gyro-bias and magnetic-distortion compensation) written out
// in C `float` (IEEE single: avr-gcc's soft float) for the AVR, so `fixahrs bench` can put
// the fixed-point core's cycles (bench_core.cpp) beside what the same algorithm costs in
// floating point on the same chip. Same canned samples, same probes:
//   id 1 = update, 9-DOF;  id 2 = update, 6-DOF (field invalid);  id 3 = angles.
// Each update takes the register counts and converts them to dps / g / uT inside the probe,
// as the fixed-point update takes counts. Equation numbers are the report's, as in
// reference.py. Build: make -C firmware/bench BOARD=uno (build/bench/<board>/bench_float.elf).
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/pgmspace.h>
#include <avr/sleep.h>
#include <math.h>

#include "bench/bench_load.h"

#define PROBE_START(id) (GPIOR0 = static_cast<uint8_t>(((id) << 1) | 1))
#define PROBE_END(id) (GPIOR0 = static_cast<uint8_t>((id) << 1))

namespace {

const float kPi = 3.14159265358979f;
const float kRadPerCount = kPi / 180.0f / 65.5f;  // +-500 dps
const float kGPerCount = 1.0f / 8192.0f;           // +-4 g
const float kUtPerCount = 0.15f;
const float kBeta = 0.8660254f * 1.5f * kPi / 180.0f;   // reference.MadgwickSettings
const float kZeta = 0.8660254f * 0.01f * kPi / 180.0f;
const float kAccelRejectionG = 0.2f;

struct Raw {
  int16_t gyro[3], accel[3], mag[3];
  bool mag_valid;
};

struct FloatAhrs {
  float q[4];
  float bias[3];
  bool initialised;
};

void qmul(const float a[4], const float b[4], float r[4]) {  // (3)
  r[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  r[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  r[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  r[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

void initial_q(const float f[3], const float* m, float q[4]) {
  // down = -f/|f|; east = down x m, north = east x down: rows of body -> NED.
  float d[3] = {-f[0], -f[1], -f[2]};
  float n = 1.0f / sqrtf(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
  for (uint8_t i = 0; i < 3; ++i) d[i] *= n;
  float R[3][3];
  if (m) {
    float e[3] = {d[1] * m[2] - d[2] * m[1], d[2] * m[0] - d[0] * m[2], d[0] * m[1] - d[1] * m[0]};
    n = 1.0f / sqrtf(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    for (uint8_t i = 0; i < 3; ++i) e[i] *= n;
    float no[3] = {e[1] * d[2] - e[2] * d[1], e[2] * d[0] - e[0] * d[2], e[0] * d[1] - e[1] * d[0]};
    for (uint8_t i = 0; i < 3; ++i) { R[0][i] = no[i]; R[1][i] = e[i]; R[2][i] = d[i]; }
    // matrix -> quaternion (Shepperd), scalar first
    float tr = R[0][0] + R[1][1] + R[2][2];
    if (tr > 0) {
      float s = 2.0f * sqrtf(1.0f + tr);
      q[0] = 0.25f * s; q[1] = (R[2][1] - R[1][2]) / s;
      q[2] = (R[0][2] - R[2][0]) / s; q[3] = (R[1][0] - R[0][1]) / s;
    } else if (R[0][0] > R[1][1] && R[0][0] > R[2][2]) {
      float s = 2.0f * sqrtf(1.0f + R[0][0] - R[1][1] - R[2][2]);
      q[0] = (R[2][1] - R[1][2]) / s; q[1] = 0.25f * s;
      q[2] = (R[0][1] + R[1][0]) / s; q[3] = (R[0][2] + R[2][0]) / s;
    } else if (R[1][1] > R[2][2]) {
      float s = 2.0f * sqrtf(1.0f + R[1][1] - R[0][0] - R[2][2]);
      q[0] = (R[0][2] - R[2][0]) / s; q[1] = (R[0][1] + R[1][0]) / s;
      q[2] = 0.25f * s; q[3] = (R[1][2] + R[2][1]) / s;
    } else {
      float s = 2.0f * sqrtf(1.0f + R[2][2] - R[0][0] - R[1][1]);
      q[0] = (R[1][0] - R[0][1]) / s; q[1] = (R[0][2] + R[2][0]) / s;
      q[2] = (R[1][2] + R[2][1]) / s; q[3] = 0.25f * s;
    }
  } else {
    const float pitch = atan2f(-d[0], sqrtf(d[1] * d[1] + d[2] * d[2]));
    const float roll = atan2f(d[1], d[2]);
    const float cp = cosf(pitch / 2), sp = sinf(pitch / 2), cr = cosf(roll / 2), sr = sinf(roll / 2);
    q[0] = cp * cr; q[1] = cp * sr; q[2] = sp * cr; q[3] = -sp * sr;
  }
}

void update(FloatAhrs* s, const Raw& raw, uint32_t dt_us) {
  float g[3], f[3], mv[3];
  for (uint8_t i = 0; i < 3; ++i) {
    g[i] = raw.gyro[i] * kRadPerCount;
    f[i] = raw.accel[i] * kGPerCount;
    mv[i] = raw.mag[i] * kUtPerCount;
  }
  const float dt = dt_us * 1e-6f;
  const float fn = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
  const bool accel_ok = fn > 0 && fabsf(fn - 1.0f) <= kAccelRejectionG;
  const float mn = sqrtf(mv[0] * mv[0] + mv[1] * mv[1] + mv[2] * mv[2]);
  const bool mag_ok = raw.mag_valid && mn > 0;
  if (!s->initialised) {
    if (!accel_ok) return;
    initial_q(f, mag_ok ? mv : nullptr, s->q);
    s->initialised = true;
    return;
  }
  float* q = s->q;
  float qe[4] = {0, 0, 0, 0};
  float we[3] = {0, 0, 0};
  if (accel_ok) {
    const float w = q[0], x = q[1], y = q[2], z = q[3];
    const float a0 = -f[0] / fn, a1 = -f[1] / fn, a2 = -f[2] / fn;
    // (25), (26): f_g and J_g^T f_g
    const float fg0 = 2 * (x * z - w * y) - a0, fg1 = 2 * (w * x + y * z) - a1,
                fg2 = 2 * (0.5f - x * x - y * y) - a2;
    float gr[4] = {-2 * y * fg0 + 2 * x * fg1, 2 * z * fg0 + 2 * w * fg1 - 4 * x * fg2,
                   -2 * w * fg0 + 2 * z * fg1 - 4 * y * fg2, 2 * x * fg0 + 2 * y * fg1};
    if (mag_ok) {
      const float m0 = mv[0] / mn, m1 = mv[1] / mn, m2 = mv[2] / mn;
      // (45), (46): h = q m q*, b = (|h_xy|, 0, h_z)
      const float qm[4] = {0, m0, m1, m2};
      const float qc[4] = {w, -x, -y, -z};
      float t[4], h[4];
      qmul(q, qm, t);
      qmul(t, qc, h);
      const float bx = sqrtf(h[1] * h[1] + h[2] * h[2]), bz = h[3];
      // (29), (30): f_b and J_b^T f_b
      const float fb0 = 2 * bx * (0.5f - y * y - z * z) + 2 * bz * (x * z - w * y) - m0;
      const float fb1 = 2 * bx * (x * y - w * z) + 2 * bz * (w * x + y * z) - m1;
      const float fb2 = 2 * bx * (w * y + x * z) + 2 * bz * (0.5f - x * x - y * y) - m2;
      gr[0] += -2 * bz * y * fb0 + (-2 * bx * z + 2 * bz * x) * fb1 + 2 * bx * y * fb2;
      gr[1] += 2 * bz * z * fb0 + (2 * bx * y + 2 * bz * w) * fb1 + (2 * bx * z - 4 * bz * x) * fb2;
      gr[2] += (-4 * bx * y - 2 * bz * w) * fb0 + (2 * bx * x + 2 * bz * z) * fb1 +
               (2 * bx * w - 4 * bz * y) * fb2;
      gr[3] += (-4 * bx * z + 2 * bz * x) * fb0 + (-2 * bx * w + 2 * bz * y) * fb1 + 2 * bx * x * fb2;
    }
    const float n = sqrtf(gr[0] * gr[0] + gr[1] * gr[1] + gr[2] * gr[2] + gr[3] * gr[3]);
    if (n > 0) {
      for (uint8_t i = 0; i < 4; ++i) qe[i] = gr[i] / n;  // (44)
      const float qc[4] = {w, -x, -y, -z};
      float o[4];
      qmul(qc, qe, o);  // (47)
      for (uint8_t i = 0; i < 3; ++i) we[i] = 2 * o[i + 1];
    }
  }
  float om[4] = {0, 0, 0, 0};
  for (uint8_t i = 0; i < 3; ++i) {
    s->bias[i] += kZeta * we[i] * dt;  // (48)
    om[i + 1] = g[i] - s->bias[i];     // (49)
  }
  float qd[4];
  qmul(q, om, qd);  // (12)
  float n2 = 0;
  for (uint8_t i = 0; i < 4; ++i) {
    q[i] += (0.5f * qd[i] - kBeta * qe[i]) * dt;  // (43), (42)
    n2 += q[i] * q[i];
  }
  const float r = 1.0f / sqrtf(n2);
  for (uint8_t i = 0; i < 4; ++i) q[i] *= r;
}

void angles(const FloatAhrs* s, float ypr[3]) {
  // reference.ypr_deg_from_q: half-angle sums, well conditioned at +-90 deg pitch
  const float w = s->q[0], x = s->q[1], y = s->q[2], z = s->q[3];
  const float mm = sqrtf((w - y) * (w - y) + (z + x) * (z + x));
  const float pm = sqrtf((w + y) * (w + y) + (z - x) * (z - x));
  float a = atan2f(z + x, w - y), b = atan2f(z - x, w + y);
  if (mm == 0) a = b;
  else if (pm == 0) b = a;
  const float k = 180.0f / kPi;
  ypr[0] = (a + b) * k;
  ypr[1] = 2 * atan2f(pm, mm) * k - 90.0f;
  ypr[2] = (a - b) * k;
  if (ypr[0] >= 180.0f) ypr[0] -= 360.0f; else if (ypr[0] < -180.0f) ypr[0] += 360.0f;
  if (ypr[2] >= 180.0f) ypr[2] -= 360.0f; else if (ypr[2] < -180.0f) ypr[2] += 360.0f;
}

}  // namespace

int main() {
  FloatAhrs f9 = {{1, 0, 0, 0}, {0, 0, 0}, false}, f6 = f9;
  Raw raw;
  load_bench_sample(0, &raw);
  update(&f9, raw, BENCH_DT_US);
  update(&f6, raw, BENCH_DT_US);
  float ypr[3];
  volatile float sink = 0;
  for (uint8_t pass = 0; pass < 2; ++pass) {
    for (uint16_t i = 1; i < BENCH_SAMPLES; ++i) {
      load_bench_sample(i, &raw);
      PROBE_START(1);
      update(&f9, raw, BENCH_DT_US);
      PROBE_END(1);
      raw.mag_valid = false;
      PROBE_START(2);
      update(&f6, raw, BENCH_DT_US);
      PROBE_END(2);
      PROBE_START(3);
      angles(&f9, ypr);
      PROBE_END(3);
      sink = ypr[0] + ypr[1] + ypr[2];
    }
  }
  (void)sink;
  cli();
  sleep_enable();
  for (;;) sleep_cpu();
}
