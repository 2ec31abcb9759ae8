"""The fixed-point core (firmware/core) through its host twin: the functions against numpy,
the axis helpers against docs/frames.md, and saturation, never overflow, for every int16
input at every full-scale range (the overflow checks run the -fsanitize=undefined build,
which aborts on any signed overflow or bad shift, in a subprocess)."""

import itertools
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from fixahrs import reference as ref
from fixahrs import twin

pytestmark = pytest.mark.host

I16 = st.integers(-32768, 32767)
I32 = st.integers(-(2**31), 2**31 - 1)
EXTREMES = (-32768, -32767, -16384, -1, 0, 1, 16384, 32766, 32767)
FS = [(g, a) for g in range(4) for a in range(4)]


def deg_err(a_deg, b_deg):
    return np.abs((np.asarray(a_deg) - np.asarray(b_deg) + 180.0) % 360.0 - 180.0)


# --- reciprocal square root, square root -------------------------------------------------


def test_rsqrt_relative_error_below_1e_4():
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.integers(1, 2**32, 200_000, dtype=np.uint64),
                        2 ** np.arange(32, dtype=np.uint64), [2**32 - 1, 3, 5, 7]]).astype(np.uint32)
    y, k = twin.rsqrt_q15(x)
    est = y.astype(float) * 2.0 ** (k.astype(float) - 31.0)
    assert np.abs(est * np.sqrt(x.astype(float)) - 1.0).max() < 1e-4
    y0, k0 = twin.rsqrt_q15([0])
    assert y0[0] == 0 and k0[0] == 0


def test_rsqrt_every_q16_input_within_4_2e_5():
    # n = x16 2^16 needs no normalising shift (k = 0) and rounds to x16 itself: this is
    # rsqrt_core_q15 on every input its node table serves (docs/filter.md: 4.1e-5 worst).
    x16 = np.arange(0x4000, 0x10000, dtype=np.uint64)
    y, k = twin.rsqrt_q15((x16 << 16).astype(np.uint32))
    assert np.all(k == 0)
    err = np.abs(y.astype(float) / 32768.0 * np.sqrt(x16 / 65536.0) - 1.0)
    assert err.max() < 4.2e-5 and err.mean() < 1.5e-5


def test_integer_sqrt():
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.integers(0, 2**32, 200_000, dtype=np.uint64), [0, 1, 2**32 - 1]])
    x = x.astype(np.uint32)
    r = twin.sqrt_int(x).astype(float)
    exact = np.sqrt(x.astype(float))
    assert np.all(np.abs(r - exact) <= np.maximum(1.0, 6e-5 * exact))


# --- atan2, asin ---------------------------------------------------------------------------


def test_atan2_within_0_003_deg_everywhere():
    rng = np.random.default_rng(2)
    y = rng.integers(-(2**31), 2**31, 300_000).astype(np.int32)
    x = rng.integers(-(2**31), 2**31, 300_000).astype(np.int32)
    small = rng.integers(-200, 200, (2, 50_000)).astype(np.int32)
    ang = np.linspace(-np.pi, np.pi, 100_001)
    ring = np.round(1e9 * np.stack([np.sin(ang), np.cos(ang)])).astype(np.int32)
    for yy, xx in ((y, x), (small[0], small[1]), (ring[0], ring[1])):
        got = twin.atan2_deg_q16(yy, xx) / 65536.0
        want = np.degrees(np.arctan2(yy.astype(float), xx.astype(float)))
        assert deg_err(got, want).max() < 0.003


@given(I32, I32)
def test_atan2_any_int32(y, x):
    got = twin.atan2_deg_q16([y], [x])[0] / 65536.0
    assert -180.0 < got <= 180.0
    if x or y:
        assert deg_err(got, math.degrees(math.atan2(y, x))) < 0.003
    else:
        assert got == 0.0


def test_atan2_axes_are_exact():
    cases = {(0, 5): 0.0, (5, 0): 90.0, (0, -5): 180.0, (-5, 0): -90.0, (-1, -(2**31)): 180.0}
    for (y, x), want in cases.items():
        assert twin.atan2_deg_q16([y], [x])[0] == round(want * 65536)
    assert abs(twin.atan2_deg_q16([7], [7])[0] / 65536 - 45.0) < 0.001


def test_asin_every_q15_input():
    s = np.arange(-32768, 32768).astype(np.int16)
    got = twin.asin_deg_q16(s) / 65536.0
    want = np.degrees(np.arcsin(s / 32768.0))
    assert deg_err(got, want).max() < 0.003


# --- quaternion -> yaw, pitch, roll --------------------------------------------------------


def random_unit_q30(n, rng):
    q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    return np.round(q * 2**30).astype(np.int32), q


def test_angles_match_the_reference():
    q30, q = random_unit_q30(50_000, np.random.default_rng(3))
    got = twin.angles_deg_q16(q30) / 65536.0
    want = np.array([ref.ypr_deg_from_q(v) for v in q30 / 2.0**30])
    keep = np.abs(want[:, 1]) < 89.0  # away from the lock yaw and roll are defined
    assert deg_err(got[keep][:, [0, 2]], want[keep][:, [0, 2]]).max() < 0.006
    assert deg_err(got[:, 1], want[:, 1]).max() < 0.01


@pytest.mark.parametrize("pitch", [89.0, 89.9, 89.99, 90.0, -89.99, -90.0, 88.0])
def test_angles_stay_correct_near_gimbal_lock(pitch):
    rng = np.random.default_rng(4)
    ypr = np.column_stack([rng.uniform(-180, 180, 2000), np.full(2000, pitch),
                           rng.uniform(-180, 180, 2000)])
    q = Rotation.from_euler("ZYX", ypr, degrees=True).as_quat(scalar_first=True)
    got = twin.angles_deg_q16(np.round(q * 2**30).astype(np.int32)) / 65536.0
    back = Rotation.from_euler("ZYX", got, degrees=True)
    err = np.degrees((Rotation.from_quat(q, scalar_first=True).inv() * back).magnitude())
    assert err.max() < 0.012  # the angles rebuild the attitude, whatever the split
    assert deg_err(got[:, 1], ypr[:, 1]).max() < 0.01


def test_declination_is_added_to_yaw():
    q30, _ = random_unit_q30(1000, np.random.default_rng(5))
    dec = round(7.33 * 65536)
    a = twin.angles_deg_q16(q30)
    b = twin.angles_deg_q16(q30, dec)
    assert np.all(((b[:, 0] - a[:, 0]) - dec) % (360 * 65536) == 0)
    assert np.array_equal(a[:, 1:], b[:, 1:])


# --- axes.h: docs/frames.md in integers -----------------------------------------------------


def sat_neg(v):
    return np.where(v == -32768, 32767, -v)


@given(st.lists(st.tuples(I16, I16, I16), min_size=1, max_size=50))
def test_ak8963_to_chip_and_chip_to_body(vs):
    v = np.array(vs, dtype=np.int64)
    chip = twin.ak8963_to_chip(v)
    assert np.array_equal(chip, np.stack([v[:, 1], v[:, 0], sat_neg(v[:, 2])], axis=1))
    body = twin.chip_to_body(v)
    assert np.array_equal(body, np.stack([v[:, 0], sat_neg(v[:, 1]), sat_neg(v[:, 2])], axis=1))


def test_axes_agree_with_the_host_frames():
    rng = np.random.default_rng(6)
    v = rng.integers(-30000, 30000, (1000, 3))
    from fixahrs import frames

    assert np.array_equal(twin.ak8963_to_chip(v), frames.ak_to_chip(v))
    assert np.array_equal(twin.chip_to_body(v), frames.chip_to_body(v))


def test_asa_adjustment_every_asa():
    h = np.array(EXTREMES + (100, -100, 333, -333, 12345, -23456), dtype=np.int64)
    for asa in range(256):
        got = twin.asa_adjust(h, asa).astype(np.int64)
        exact = h * ((asa - 128) * 0.5 / 128 + 1)  # AK8963 datasheet 8.3.11
        want = np.clip(np.sign(exact) * np.floor(np.abs(exact) + 0.5), -32768, 32767)
        assert np.array_equal(got, want), asa


# --- the filter: saturation, never overflow --------------------------------------------------


def level_start(fs_accel):
    """One ordinary level sample so the filter leaves INITIALISING."""
    return [0, 0, 0], [0, 0, -int(twin.ACCEL_LSB_PER_G[fs_accel])], [150, 0, 250]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(FS), st.lists(st.tuples(*(I16,) * 9, st.booleans()), min_size=1,
                                      max_size=40))
# +-2000 dps at 100 Hz, where p's unit is 7.6e-6 rad: the normalised increment (ahrs_fx.cpp)
# once left |q| 8.5e-6 off after two steps there; that dt now measures |q| every sample
@example((3, 0), [(-185, 236, -1996, -1, -18, 0, -3, 2, -1, False),
                  (-1, 911, -2103, 3, 0, -13, 0, 0, 348, False)])
def test_any_int16_input_keeps_a_unit_quaternion(fs, samples):
    gfs, afs = fs
    g0, a0, m0 = level_start(afs)
    s = np.array(samples, dtype=np.int64)
    gyro = np.vstack([g0, s[:, 0:3]])
    accel = np.vstack([a0, s[:, 3:6]])
    mag = np.vstack([m0, s[:, 6:9]])
    valid = np.concatenate([[True], s[:, 9].astype(bool)])
    out = twin.run(gyro, accel, mag, valid, 10_000, twin.TwinSettings(gyro_fs=gfs, accel_fs=afs))
    assert np.abs(np.linalg.norm(out.q, axis=1) - 1.0).max() < 1e-5
    ypr = out.ypr_deg
    assert np.all((ypr[:, 0] >= -180) & (ypr[:, 0] < 180) & (np.abs(ypr[:, 1]) <= 90))
    rail = lambda v: np.any((v == 32767) | (v == -32768), axis=1)  # noqa: E731
    assert np.array_equal(out.flags & ref.FLAG_GYRO_SATURATED > 0, rail(gyro) & (np.arange(len(gyro)) > 0))
    assert np.all(out.flags[1:][rail(accel[1:])] & ref.FLAG_ACCEL_SATURATED)


def test_saturating_rates_saturate_instead_of_wrapping():
    """A gyro held at +32767 counts turns the board at the range's full rate, never backwards."""
    for gfs in range(4):
        n = 51
        gyro = np.zeros((n, 3), np.int64)
        gyro[1:, 2] = 32767
        accel = np.tile([0, 0, -8192], (n, 1))
        out = twin.run(gyro, accel, None, None, 10_000,
                       twin.TwinSettings(gyro_fs=gfs, zeta_q24=0, beta_q16=0))
        yaw = np.unwrap(np.radians(out.ypr_deg[:, 0]))
        rate = np.degrees(yaw[-1] - yaw[0]) / 0.5
        # the report's first-order step (13) turns by 2 atan(w dt / 2) per sample
        half = math.radians(32767 / twin.GYRO_LSB_PER_DPS[gfs]) * 0.01 / 2
        assert rate == pytest.approx(math.degrees(2 * math.atan(half)) / 0.01, rel=2e-4)


UBSAN_SCRIPT = textwrap.dedent("""
    import itertools, numpy as np
    from fixahrs import twin
    ext = np.array({ext})
    rng = np.random.default_rng(7)
    for gfs in range(4):
        for afs in range(4):
            s = twin.TwinSettings(gyro_fs=gfs, accel_fs=afs)
            t = twin.Twin(s, ubsan=True)
            lsb = int(twin.ACCEL_LSB_PER_G[afs])
            t.update([[0, 0, 0]], [[0, 0, -lsb]], [[100, 0, 200]], [1], 10000)
            combos = np.array(list(itertools.product(ext, repeat=3)))
            n = len(combos)
            for shift in range(3):
                t.update(np.roll(combos, shift, 0), combos, np.roll(combos, 2 * shift + 1, 0),
                         np.arange(n) % 3 > 0, rng.integers(0, 200000, n))
                t.update(rng.integers(-32768, 32768, (n, 3)),
                         np.tile([0, 0, -lsb], (n, 1)) + rng.integers(-lsb // 4, lsb // 4, (n, 3)),
                         rng.integers(-32768, 32768, (n, 3)), np.ones(n), 10000)
            q = np.zeros((len(combos), 4), np.int32)
            twin.angles_deg_q16(np.vstack([combos[:, [0, 1, 2, 0]], [[-2**31, 2**31 - 1, 0, 0]]]))
            twin.atan2_deg_q16([-2**31, 2**31 - 1, 0, -2**31], [-2**31, -2**31, 0, 2**31 - 1])
    print("ok")
""")


def test_no_undefined_behaviour_at_any_range_ubsan():
    """Every extreme combination at every full-scale range through the UBSan build."""
    twin.library(ubsan=True)  # build it here, so a build failure is reported as such
    code = UBSAN_SCRIPT.format(ext=list(EXTREMES))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-3000:]
    assert "runtime error" not in proc.stderr


def test_extreme_dt_is_clamped_and_flagged():
    out = twin.run([[0, 0, 0], [100, 0, 0], [100, 0, 0]], np.tile([0, 0, -8192], (3, 1)),
                   None, None, [0, 10_000_000, 0])
    assert out.flags[1] & ref.FLAG_DT_CLAMPED and not out.flags[2] & ref.FLAG_DT_CLAMPED
    assert np.all(np.isfinite(out.q))


def test_state_fits_the_avr():
    assert twin.library().fxt_state_size() <= 212  # bytes, host layout (AVR packs tighter: 205)


@pytest.mark.parametrize("combo", list(itertools.product([0, 3], [0, 3])))
def test_level_board_reads_level_at_every_range(combo):
    gfs, afs = combo
    lsb = int(twin.ACCEL_LSB_PER_G[afs])
    n = 200
    out = twin.run(np.zeros((n, 3)), np.tile([0, 0, -lsb], (n, 1)), np.tile([150, 0, 260], (n, 1)),
                   np.ones(n), 10_000, twin.TwinSettings(gyro_fs=gfs, accel_fs=afs))
    # noise-free input: Madgwick's normalised step jitters by up to 2 beta dt (0.026 deg)
    assert np.abs(out.ypr_deg[-1]).max() < 2 * math.degrees(2 * 1486 / 65536 * 0.01)
