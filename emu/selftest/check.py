"""check.py NAME EXPR -- evaluates EXPR over a self-test run's outputs.

j is NAME.json (the report), log the records of NAME.log (the model log,
docs/emulator.md), uart the lines of NAME.out (either empty when missing). Exit 0 when EXPR is true.
The helpers below hold the longer checks of the --input runs, whose file
mkinput writes: row k at t = 0.001 + 0.005 k, gyro (k, -k/2, 0) dps,
accel (0, 0, 1) g, 30 C, and a field over the AK8963's range from 0.5 s.
"""
import collections
import json
import math
import struct
import sys

Rec = collections.namedtuple("Rec", "kind flags row t_ns v")
T0, DT, N_ROWS, HOFL_T = 0.001, 0.005, 200, 0.5


def read(path, mode="rb"):
    """The file's contents; a run without --model-log or --uart-out has none."""
    try:
        with open(path, mode, **({} if "b" in mode else {"errors": "replace"})) as f:
            return f.read()
    except FileNotFoundError:
        return b"" if "b" in mode else ""


def load(name):
    with open(name + ".json") as f:
        j = json.load(f)
    log = []
    data = read(name + ".log")
    for i in range(0, len(data), 32):
        kind, flags, _, row, t_ns, *v = struct.unpack("<BBHIQ8h", data[i:i + 32])
        log.append(Rec(kind, flags, row, t_ns, v))
    uart = read(name + ".out", "r").splitlines()
    return j, log, uart


def half_away(x):
    return int(math.copysign(math.floor(abs(x) + 0.5), x))


def fail(msg):
    print("     " + msg)
    return False


def row_values_ok(r):
    k = r.row
    want = [0, 0, 16384, half_away(9 * 333.87), 131 * k, half_away(-k / 2 * 131), 0, 0]
    return r.v == want or fail("row %d: %s, want %s" % (k, r.v, want))


def gyro_steps(uart, step):
    g = [int(l.split()[1]) for l in uart if l.startswith("G ")]
    if g:
        g = g[:g.index(max(g)) + 1]    # past the last row the value is held
    steps = {b - a for a, b in zip(g, g[1:])}
    return (len(g) > 50 and steps == {step}) or fail("G steps %s over %d lines" % (steps, len(g)))


def rows_ok(j, log, uart):
    mpu = [r for r in log if r.kind == 1]
    if j["mpu_samples"] != N_ROWS or len(mpu) != N_ROWS:
        return fail("samples %d/%d" % (j["mpu_samples"], len(mpu)))
    for k, r in enumerate(mpu):
        if r.row != k or abs(r.t_ns - (T0 + DT * k) * 1e9) > 100:
            return fail("record %d: row %d t_ns %d" % (k, r.row, r.t_ns))
        if not row_values_ok(r):
            return False
    return gyro_steps(uart, 131)


def held_row(t_ns):
    return min(N_ROWS - 1, max(0, math.floor((t_ns / 1e9 - T0) / DT + 1e-9)))


def odr_ok(j, log, uart):
    mpu = [r for r in log if r.kind == 1]
    if j["mpu_samples"] != len(mpu):
        return fail("samples %d, records %d" % (j["mpu_samples"], len(mpu)))
    for r in mpu:
        if r.row != held_row(r.t_ns):
            return fail("t %d ns holds row %d, want %d" % (r.t_ns, r.row, held_row(r.t_ns)))
        if not row_values_ok(r):
            return False
    late = [r.t_ns for r in mpu if r.t_ns > 2e6]
    gaps = {b - a for a, b in zip(late, late[1:])}
    if gaps != {10000000}:
        return fail("sample spacing %s ns" % gaps)
    return gyro_steps(uart, 262)


def hofl_ok(log):
    mag = [r for r in log if r.kind == 2]
    if len(mag) < 50:
        return fail("%d AK8963 records" % len(mag))
    for r in mag:
        big = T0 + DT * held_row(r.t_ns) >= HOFL_T
        if bool(r.flags & 1) != big or r.row != held_row(r.t_ns):
            return fail("t %d ns: flags %d row %d" % (r.t_ns, r.flags, r.row))
        if not r.flags & 2 and bool(r.v[4] & 0x08) != big:
            return fail("t %d ns: ST2 %#x" % (r.t_ns, r.v[4]))
    return True


def profile_total(name):
    """The cycles of NAME.prof (--profile: "0xADDR cycles" lines), 0 without it."""
    return sum(int(line.split()[1]) for line in read(name + ".prof", "r").splitlines())


def main():
    name, expr = sys.argv[1], sys.argv[2]
    j, log, uart = load(name)
    env = dict(globals(), j=j, log=log, uart=uart)
    try:
        ok = eval(expr, env)
    except Exception as e:  # a missing key is a failed check, with its reason
        ok = fail("%s: %r" % (expr, e))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
