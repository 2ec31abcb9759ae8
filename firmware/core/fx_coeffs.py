#!/usr/bin/env python3
"""Generates the constants of fx_math.cpp and fx_atan.cpp (run: python3 firmware/core/fx_coeffs.py).

- rsqrt nodes (fx_math.cpp): 32768/sqrt(x) at 129 nodes on [0.25, 1] (1/256 apart below
  1/2, 1/128 above), chosen so that linear interpolation between them has the least
  maximum relative error (a linear programme; the first node clamped to 0xFFFF); the
  worst error of the integer formula over every Q16 input is printed.
- reciprocal seed: 1/x on [0.5, 1) in 8 equal segments, lines A - B x; Q14.
- atan tables (fx_atan.cpp, --atan): (180/pi) atan(t) in degrees Q16 and
  65535 sqrt((1 + t^2)/2) at the 65 nodes t = i/64, chosen so that linear interpolation
  between them is minimax (a linear programme; atan(0) pinned to 0 so the axes are exact).
Run with --constants for the per-range gyro constants of ahrs_fx.cpp.
The seed fits are least squares reweighted toward minimax (Lawson's algorithm).
"""
import numpy as np


def lawson(f, lo, hi, basis, rel=False, n=6000, iters=60):
    x = np.linspace(lo, hi, n)
    a = np.stack(basis(x), axis=1)
    y = f(x)
    w = np.ones(n)
    scale = 1.0 / np.abs(y) if rel else np.ones(n)
    for _ in range(iters):
        c, *_ = np.linalg.lstsq(a * (w * scale)[:, None], y * w * scale, rcond=None)
        e = np.abs((a @ c - y) * scale)
        w = w * (e / e.max() + 1e-6)
        w /= w.sum()
    return c, np.abs((a @ c - y) * scale).max()


def lines(f, edges):
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        (c0, c1), err = lawson(f, lo, hi, lambda x: [np.ones_like(x), x], rel=True)
        out.append((round(c0 * 16384), round(-c1 * 16384), err))
    return out


def rsqrt_nodes(m=24):
    """fx_rsqrt_node: the nodes and the worst relative error of rsqrt_core_q15 over every
    x16 in [2^14, 2^16)."""
    from scipy.optimize import linprog
    xs = np.concatenate([0.25 + np.arange(65) / 256, 0.5 + np.arange(1, 65) / 128])
    x, a = [], []
    for i in range(128):
        xi = np.linspace(xs[i], xs[i + 1], m)
        f = (xi - xs[i]) / (xs[i + 1] - xs[i])
        r = np.zeros((m, 129))
        r[:, i], r[:, i + 1] = 1 - f, f
        x.append(xi)
        a.append(r)
    x, a = np.concatenate(x), np.concatenate(a)
    y = 32768 / np.sqrt(x)
    aw, yw, one = a / y[:, None], np.ones_like(y), np.ones((len(x), 1))
    cost = np.zeros(130)
    cost[-1] = 1
    r = linprog(cost, A_ub=np.block([[aw, -one], [-aw, -one]]), b_ub=np.concatenate([yw, -yw]),
                bounds=[(None, 65535)] + [(None, None)] * 128 + [(0, None)], method="highs")
    n = np.round(r.x[:129]).astype(np.int64)
    x16 = np.arange(0x4000, 0x10000)
    up = x16 >= 0x8000
    i = np.where(up, 64 + ((x16 >> 9) & 63), (x16 >> 8) & 63)
    t = np.where(up, (x16 & 0x1FF) << 7, (x16 & 0xFF) << 8)
    yi = n[i] - (((n[i] - n[i + 1]) * t + 0x8000) >> 16)
    return n, np.abs(yi / 32768 * np.sqrt(x16 / 65536) - 1).max()


def main():
    n, e = rsqrt_nodes()
    print("// fx_rsqrt_node, worst relative error of rsqrt_core_q15 %.2e" % e)
    print("    " + "\n    ".join(", ".join(str(v) for v in n[k:k + 12]) + ","
                                 for k in range(0, 129, 12)))
    rc = lines(lambda x: 1 / x, np.linspace(0.5, 1.0, 9))
    print("// reciprocal seed A, B (Q14), worst relative error %.2e" % max(e for *_, e in rc))
    print("A:", ", ".join(str(a) for a, b, e in rc))
    print("B:", ", ".join(str(b) for a, b, e in rc))
    deg = 180 / np.pi
    c0 = 58671 / 1024  # 180/pi in Q10, pinned so the constant term adds no rounding
    tail = lambda x: [x ** k for k in range(1, 6)]  # noqa: E731
    at, e = lawson(lambda u: deg * np.arctan(np.sqrt(u)) / np.sqrt(u) - c0, 1e-12, 1.0, tail)
    fmt = (10, 11, 12, 13, 13)  # Q of c1..c5: each partial Horner sum's range allows it
    print("// atan P(u) = c0 + u(c1 + u(c2 + ...)), max err %.2e deg; c1..c5 in Q%s:"
          % (e, fmt), [round(c * 2 ** q) for c, q in zip(at, fmt)])


def minimax_nodes(f, n, rel=False, pin0=False, m=40):
    """Node values c_0..c_n of the piecewise-linear interpolant of f on [0, 1] (n equal
    intervals) with the least maximum (relative, with rel) error; c_0 = 0 with pin0."""
    from scipy.optimize import linprog
    x = np.concatenate([np.linspace(k / n, (k + 1) / n, m) for k in range(n)])
    a = np.clip(1 - np.abs(x[:, None] * n - np.arange(n + 1)[None, :]), 0, None)
    if pin0:
        a = a[:, 1:]
    y = f(x)
    w = 1 / np.abs(y) if rel else np.ones_like(y)
    aw, yw, one = a * w[:, None], y * w, np.ones((len(x), 1))
    nv = a.shape[1]
    cost = np.zeros(nv + 1)
    cost[-1] = 1  # minimise z subject to |aw c - yw| <= z
    r = linprog(cost, A_ub=np.block([[aw, -one], [-aw, -one]]), b_ub=np.concatenate([yw, -yw]),
                bounds=[(None, None)] * nv + [(0, None)], method="highs")
    c = np.concatenate([[0.0], r.x[:nv]]) if pin0 else r.x[:nv]
    return np.round(c).astype(np.int64), r.x[-1]


def atan_tables():
    """The tables of fx_atan.cpp: kAtanLo/kAtanHi (atan in deg Q16, low word and high byte)
    and kNormG (65535 sqrt((1 + t^2)/2)), 65 nodes each."""
    deg = 180 / np.pi
    t, e = minimax_nodes(lambda x: deg * np.arctan(x) * 65536, 64, pin0=True)
    g, eg = minimax_nodes(lambda x: np.sqrt((1 + x * x) / 2) * 65535, 64, rel=True)
    assert t.max() < 2**24 and np.diff(t).max() < 2**16 and g.max() < 2**16 and np.diff(g).min() >= 0
    wrap = lambda v: "\n    ".join(", ".join(str(x) for x in v[k:k + 12]) + ","  # noqa: E731
                                   for k in range(0, len(v), 12))
    print("// atan, deg Q16: interpolation error %.5f deg (before rounding)" % (e / 65536))
    print("kAtanLo:\n    " + wrap(t & 0xFFFF))
    print("kAtanHi:\n    " + wrap(t >> 16))
    print("// 65535 sqrt((1 + t^2)/2): relative interpolation error %.2e" % eg)
    print("kNormG:\n    " + wrap(g))


def constants():
    """The per-range constants of ahrs_fx.cpp and the default gains of ahrs_fx.h."""
    import math
    for fs, lsb in enumerate((131.0, 65.5, 32.8, 16.4)):
        rpc = math.pi / 180 / lsb
        print(f"fs {fs}: kGyroUs {round(rpc * 2**61 * 1e-6)}  kZetaC {round(1.024e-3 / rpc * 2**16)}")
    print("kBetaC", round(2**31 * 1e-6 * 2**16))
    print("beta_q16", round(math.sqrt(0.75) * math.radians(1.5) * 2**16),
          "zeta_q24", round(math.sqrt(0.75) * math.radians(0.01) * 2**24))


if __name__ == "__main__":
    import sys
    if "--constants" in sys.argv:
        constants()
    elif "--atan" in sys.argv:
        atan_tables()
    else:
        main()
