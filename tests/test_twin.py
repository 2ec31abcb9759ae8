"""The fixed-point filter (firmware/core, through the host twin) against the float64
reference (host/fixahrs/reference.py) on synthetic trajectories, and the twin against the
same sources compiled for and run on the emulated AVR, bit for bit.

The trajectories come from scipy rotations (host/fixahrs/trajectory.py) and the calibrated
sensor error model (host/fixahrs/sensors.py) at 100 Hz, quantised to the registers' counts;
the reference gets exactly those counts, scaled, so every difference is the fixed point's.
Fidelity target: <= 0.01 deg RMS and <= 0.05 deg max per axis over 100 s.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from fixahrs import reference as ref
from fixahrs import twin
from fixahrs.counts import quantize
from fixahrs.sensors import SensorErrors, SensorModel
from fixahrs.trajectory import truth

RATE_HZ = 100.0
DT_US = 10_000
MAG_UT_PER_COUNT = 0.15  # AK8963 16-bit, after the ASA adjustment


def counts(scenario, seconds, settings: twin.TwinSettings, seed=3, errors=None):
    """Body-axis register counts of a scenario at 100 Hz (docs/frames.md: body = (x, -y, -z)
    of the chip)."""
    tr = truth(scenario, seconds, RATE_HZ)
    rows = SensorModel(errors or SensorErrors(), seed=seed, row_rate_hz=RATE_HZ).rows(tr)
    flip = np.array([1.0, -1.0, -1.0])
    g = quantize(rows[:, 1:4] * flip * twin.GYRO_LSB_PER_DPS[settings.gyro_fs])
    a = quantize(rows[:, 4:7] * flip * twin.ACCEL_LSB_PER_G[settings.accel_fs])
    m = quantize(rows[:, 7:10] * flip / MAG_UT_PER_COUNT)
    return tr, g, a, m


def reference_of(g, a, m, settings: twin.TwinSettings, mag_valid=None, dt_us=None):
    n = len(g)
    dt = np.full(n, DT_US) if dt_us is None else np.asarray(dt_us)
    t = np.concatenate([[0.0], np.cumsum(dt[1:]) * 1e-6])
    return ref.run(t, g / twin.GYRO_LSB_PER_DPS[settings.gyro_fs], a * settings.accel_g_per_count,
                   m, mag_valid=mag_valid, settings=settings.reference())


def axis_errors(tw: twin.TwinRun, rs: ref.RunResult):
    return np.abs((tw.ypr_deg - rs.ypr_deg + 180.0) % 360.0 - 180.0)


@pytest.mark.host
@pytest.mark.parametrize("scenario", ["static", "tilted", "thesis", "aerobatic"])
def test_fidelity_9dof(scenario):
    cfg = twin.TwinSettings()
    _, g, a, m = counts(scenario, 100.0, cfg)
    tw = twin.run(g, a, m, None, DT_US, cfg)
    rs = reference_of(g, a, m, cfg)
    err = axis_errors(tw, rs)
    assert np.sqrt(np.mean(err**2, axis=0)).max() <= 0.01
    assert err.max() <= 0.05
    assert np.array_equal(tw.flags, rs.flags)


@pytest.mark.host
def test_aerobatic_covers_the_envelope():
    """The aerobatic run is the hard case: full yaw turns, pitch +-80, roll beyond 90."""
    tr, *_ = counts("aerobatic", 100.0, twin.TwinSettings())
    ypr = tr.ypr_deg
    assert np.ptp(ypr[:, 0]) > 350 and np.abs(ypr[:, 1]).max() > 79 and np.abs(ypr[:, 2]).max() > 90


@pytest.mark.host
@pytest.mark.parametrize("gyro_fs,accel_fs", [(0, 0), (1, 1), (2, 2), (3, 3), (3, 0)])
def test_fidelity_at_every_range(gyro_fs, accel_fs):
    cfg = twin.TwinSettings(gyro_fs=gyro_fs, accel_fs=accel_fs)
    _, g, a, m = counts("thesis", 60.0, cfg)
    err = axis_errors(twin.run(g, a, m, None, DT_US, cfg), reference_of(g, a, m, cfg))
    assert np.sqrt(np.mean(err**2, axis=0)).max() <= 0.01 and err.max() <= 0.05


@pytest.mark.host
@pytest.mark.parametrize("scenario", ["tilted", "thesis", "aerobatic"])
def test_fidelity_6dof(scenario):
    """Without the field nothing pulls yaw back in either filter, so any difference of the
    integration adds up instead of being corrected: kdt's truncation alone (2e-5 at 100 Hz,
    before its fraction's sigma-delta) put the aerobatic yaw 0.05 deg RMS off. The
    pitch-80 moments of that run magnify a heading difference in the yaw angle, hence
    its max."""
    cfg = twin.TwinSettings()
    _, g, a, _ = counts(scenario, 100.0, cfg)
    tw = twin.run(g, a, None, None, DT_US, cfg)
    rs = reference_of(g, a, None, cfg)
    err = axis_errors(tw, rs)
    assert np.sqrt(np.mean(err**2, axis=0)).max() <= 0.01
    assert err.max() <= 0.05


@pytest.mark.host
def test_field_dropouts_and_heading_alignment():
    cfg = twin.TwinSettings()
    _, g, a, m = counts("thesis", 60.0, cfg)
    valid = np.ones(len(g), bool)
    valid[:50] = False  # starts without a field: heading aligned when it arrives
    valid[1000:1300] = False  # 3 s of HOFL / stale field: 6-DOF meanwhile
    tw = twin.run(g, a, m, valid, DT_US, cfg)
    rs = reference_of(g, a, m, cfg, mag_valid=valid)
    assert np.array_equal(tw.flags, rs.flags)
    assert tw.flags[0] & ref.FLAG_HEADING_UNALIGNED and not tw.flags[50] & ref.FLAG_HEADING_UNALIGNED
    err = axis_errors(tw, rs)
    assert np.sqrt(np.mean(err**2, axis=0)).max() <= 0.01 and err.max() <= 0.05


@pytest.mark.host
def test_gyro_bias_estimate_matches_the_reference():
    cfg = twin.TwinSettings(zeta_q24=round(math.sqrt(0.75) * math.radians(0.05) * 2**24))
    _, g, a, m = counts("static", 100.0, cfg, errors=SensorErrors.ideal())
    g = g + np.array([20, -13, 16])  # 0.3, -0.2, 0.25 dps of bias at +-500 dps
    tw = twin.run(g, a, m, None, DT_US, cfg)
    rs = reference_of(g, a, m, cfg)
    bias_dps = tw.gyro_bias_q16[-1] / 65536.0 / twin.GYRO_LSB_PER_DPS[cfg.gyro_fs]
    assert np.allclose(bias_dps, np.degrees(rs.gyro_bias_rads[-1]), atol=0.002)
    assert np.allclose(bias_dps, [0.305, -0.198, 0.244], atol=0.03)


@pytest.mark.host
def test_zeta_holds_the_heading_against_a_half_degree_per_second_bias():
    """The issue's target: 0.5 deg/s of gyro bias on every axis, 100 s of the thesis motion,
    the default gains: the heading moves by less than 2 deg from the unbiased run, and zeta
    is removing the bias (measured: 0.54 deg at most, 0.26 deg at the end, 0.23-0.25 deg/s
    estimated; without zeta 0.54 deg at the end)."""
    cfg = twin.TwinSettings()
    _, g, a, m = counts("thesis", 100.0, cfg)
    g_biased = g + round(0.5 * twin.GYRO_LSB_PER_DPS[cfg.gyro_fs])
    clean = twin.run(g, a, m, None, DT_US, cfg)
    biased = twin.run(g_biased, a, m, None, DT_US, cfg)
    heading = (biased.ypr_deg[:, 0] - clean.ypr_deg[:, 0] + 180.0) % 360.0 - 180.0
    assert np.abs(heading).max() < 2.0
    bias_dps = biased.gyro_bias_q16[-1] / 65536.0 / twin.GYRO_LSB_PER_DPS[cfg.gyro_fs]
    assert np.all((bias_dps > 0.15) & (bias_dps < 0.5))
    no_zeta = twin.TwinSettings(zeta_q24=0)
    drift = twin.run(g_biased, a, m, None, DT_US, no_zeta).ypr_deg[-1, 0] - \
        twin.run(g, a, m, None, DT_US, no_zeta).ypr_deg[-1, 0]
    assert abs(heading[-1]) < 0.7 * abs(drift)


@pytest.mark.host
def test_accel_rejection_matches_the_reference():
    cfg = twin.TwinSettings()
    _, g, a, m = counts("tilted", 10.0, cfg)
    a = a.copy()
    a[200:220] = (a[200:220] * 1.5).astype(int)  # a 0.5 g push
    tw = twin.run(g, a, m, None, DT_US, cfg)
    rs = reference_of(g, a, m, cfg)
    assert np.all(tw.flags[200:220] & ref.FLAG_ACCEL_REJECTED)
    assert np.array_equal(tw.flags, rs.flags)
    assert axis_errors(tw, rs).max() <= 0.05


@pytest.mark.host
def test_jittery_dt_from_timestamps():
    cfg = twin.TwinSettings()
    _, g, a, m = counts("aerobatic", 30.0, cfg)
    dt = DT_US + np.random.default_rng(9).integers(-300, 300, len(g))
    tw = twin.run(g, a, m, None, dt, cfg)
    rs = reference_of(g, a, m, cfg, dt_us=dt)
    err = axis_errors(tw, rs)
    assert np.sqrt(np.mean(err**2, axis=0)).max() <= 0.01 and err.max() <= 0.05


@pytest.mark.host
def test_default_gains_are_the_references():
    cfg = twin.default_settings()
    assert cfg == twin.TwinSettings()
    r = ref.MadgwickSettings()
    assert cfg.beta_q16 == round(r.beta * 2**16) and cfg.zeta_q24 == round(r.zeta * 2**24)
    assert cfg.accel_rejection_mg == round(r.accel_rejection_g * 1000)


@pytest.mark.host
def test_initial_orientation_needs_no_convergence():
    cfg = twin.TwinSettings()
    tr, g, a, m = counts("tilted", 0.05, cfg, errors=SensorErrors.ideal())
    tw = twin.run(g, a, m, None, DT_US, cfg)
    assert np.abs(tw.ypr_deg[0] - [30.0, 20.0, -15.0]).max() < 0.25  # 0.15 uT of ~25 uT: 0.3 deg per LSB
    rs = reference_of(g, a, m, cfg)
    assert axis_errors(tw, rs)[0].max() < 0.01  # TRIAD in Q15 rows


@pytest.mark.host
def test_blocks_and_one_run_agree():
    cfg = twin.TwinSettings()
    _, g, a, m = counts("thesis", 5.0, cfg)
    whole = twin.run(g, a, m, None, DT_US, cfg)
    t = twin.Twin(cfg)
    parts = [t.update(g[i:i + 77], a[i:i + 77], m[i:i + 77], None, DT_US) for i in range(0, len(g), 77)]
    assert np.array_equal(np.vstack([p.q_q30 for p in parts]), whole.q_q30)


# --- the emulated AVR against the twin, bit for bit ------------------------------------------


def assert_bit_equal(avr: twin.TwinRun, host: twin.TwinRun):
    """Every output of every sample the same, else the first sample that differs."""
    for field in ("q_q30", "ypr_deg_q16", "flags", "gyro_bias_q16"):
        got, want = getattr(avr, field), getattr(host, field)
        assert got.shape == want.shape, field
        bad = np.flatnonzero(np.any(np.atleast_2d(got.T).T != np.atleast_2d(want.T).T, axis=-1))
        assert bad.size == 0, f"{field} differs first at sample {bad[:1]}"


def extreme_vectors(n, seed=11):
    """A realistic run with extreme and saturating samples, dropouts and odd dt mixed in."""
    rng = np.random.default_rng(seed)
    cfg = twin.TwinSettings()
    _, g, a, m = counts("aerobatic", n / RATE_HZ, cfg, seed=seed)
    g, a, m = g.copy(), a.copy(), m.copy()
    ext = np.array([-32768, -32767, -1, 0, 1, 32766, 32767])
    for arr in (g, a, m):
        rows = rng.random(n) < 0.03
        arr[rows] = rng.choice(ext, (rows.sum(), 3))
        rows = rng.random(n) < 0.02
        arr[rows] = rng.integers(-32768, 32768, (rows.sum(), 3))
    valid = rng.random(n) > 0.05
    dt = np.full(n, DT_US)
    odd = rng.random(n) < 0.02
    dt[odd] = rng.choice([0, 1, 9_999, 20_000, 65_535, 65_536, 1_000_000], odd.sum())
    return g, a, m, valid, dt


@pytest.mark.parametrize("settings", [twin.TwinSettings(),
                                      twin.TwinSettings(gyro_fs=3, accel_fs=0, beta_q16=20000,
                                                        zeta_q24=60000, accel_rejection_mg=0,
                                                        declination_deg_q16=-480000)],
                         ids=["defaults", "extremes"])
def test_avr_and_twin_agree_bit_for_bit(emulator, board, settings):
    n = 10_000
    g, a, m, valid, dt = extreme_vectors(n)
    avr = twin.run_on_avr(g, a, m, valid, dt, settings, board=board)
    host = twin.run(g, a, m, valid, dt, settings)
    assert_bit_equal(avr, host)


def edge_vectors():
    """Segments that drive the assembly's rare branches (core/avr/ahrs_fx_avr.S): ideal
    static samples (the gradient vanishes: tiny (s, v) and u = 0), started without a field
    (the heading aligned when it arrives), a field along gravity
    (h_x = h_y = 0: sqrt of 0), full-scale gyro over too long a dt (clamped: the full
    renormalisation), a fast constant rotation with the largest zeta at +-250 deg/s, the
    bias estimate swinging by a fifth of its range, and the same at 1 kHz and 4 kHz (the
    shift to Q30 by whole bytes) and at 500 and 200 Hz (a shift of 7 and 6 bits: left
    into a fifth byte, which is then dropped). (Its +-2^30 clamp, 16384 counts, is out
    of reach: the correction, at most 2 beta = 115 deg/s = 15,000 counts at +-250 deg/s, can
    never hold an attitude against that much.) The first part's dt alternates between two
    values, as a board's do, with a third now and then: the dt constants' slots (one per
    value of dt's two low bits) hit, and replaced by a dt 4 us from theirs. Then the field's
    length swept from 20 to 2,300 counts (the block shift's byte, 24-bit and bit paths).
    Then 1 kHz with the field renewed every tenth sample, as the AK8963's at 100 Hz (the
    unit vector kept for the same counts: reused, replaced),
    its intervals a board's 998.6 us with stamps up to 4 us late now and then (every slot
    in use, and replaced).
    Last, dt = 3579 us, where kdt is 0xFFFF at +-250 deg/s (its fraction is then 0, as
    kdt + 1 would not fit)."""
    cfg = twin.TwinSettings(gyro_fs=0)
    _, g, a, m = counts("static", 15.0, cfg, errors=SensorErrors.ideal())
    n = len(g)
    vertical = np.tile([0, 0, 300], (500, 1))
    rail = np.tile([32767, -32767, 32767], (300, 1))
    spin = np.tile([20000, 0, 0], (3000, 1))
    gg = np.concatenate([g, np.zeros((500, 3), int), rail, spin, spin[:2000], spin[:2000]])
    aa = np.concatenate([a, np.tile(a[0], (500 + 300 + 7000, 1))])
    mm = np.concatenate([m, vertical, np.tile(m[0], (300 + 7000, 1))])
    board = DT_US + 13 + np.arange(n + 500) % 2
    board[::37] += 3
    sweep = np.rint(m[0] * np.geomspace(0.06, 7.0, 1500)[:, None]).astype(int)
    gg = np.concatenate([gg, np.zeros((len(sweep), 3), int)])
    aa = np.concatenate([aa, np.tile(a[0], (len(sweep), 1))])
    mm = np.concatenate([mm, sweep])
    dt = np.concatenate([board, np.full(300, 100_000),
                         np.full(3000, 65_535), np.full(1000, 1000), np.full(1000, 250),
                         np.full(1000, 2000), np.full(1000, 5000), np.full(len(sweep), DT_US)])
    fields = m[0] + np.random.default_rng(7).integers(-40, 41, (100, 3))
    for i in range(1, 100, 2):  # each odd one a step from the last: 1 or 256 counts on x, y, z
        fields[i] = fields[i - 1]
        fields[i, (i // 2) % 3] += 1 if i % 4 == 1 else 256
    held = np.repeat(fields, 10, axis=0)  # 100 fields, ten samples each
    gg = np.concatenate([gg, g[:len(held)]])
    aa = np.concatenate([aa, a[:len(held)]])
    mm = np.concatenate([mm, held])
    stamps = np.floor(np.arange(len(held) + 1) * 998.63)
    stamps[::7] += np.arange(len(stamps[::7])) % 5  # 0..4 us late
    dt = np.concatenate([dt, np.diff(stamps).astype(int)])
    gg = np.concatenate([gg, np.tile([3000, -2000, 1000], (50, 1))])  # kdt = 0xFFFF
    aa = np.concatenate([aa, np.tile(a[0], (50, 1))])
    mm = np.concatenate([mm, np.tile(m[0], (50, 1))])
    dt = np.concatenate([dt, np.full(50, 3579)])
    valid = np.ones(len(gg), bool)
    valid[:50] = False  # started without a field: unaligned, then aligned by initialise()
    return gg, aa, mm, valid, dt


def test_avr_and_twin_agree_on_edge_cases(emulator, board):
    g, a, m, valid, dt = edge_vectors()
    settings = twin.TwinSettings(gyro_fs=0, zeta_q24=65535)
    avr = twin.run_on_avr(g, a, m, valid, dt, settings, board=board)
    host = twin.run(g, a, m, valid, dt, settings)
    assert np.abs(host.gyro_bias_q16).max() > 2**27  # a fifth of the range
    assert np.any(host.flags & ref.FLAG_DT_CLAMPED)
    assert host.flags[10] & ref.FLAG_HEADING_UNALIGNED and not host.flags[60] & ref.FLAG_HEADING_UNALIGNED
    assert_bit_equal(avr, host)


def test_avr_and_twin_agree_with_the_field_along_gravity(emulator, board):
    """A turn with the field parallel to gravity: h_z^2 then exceeds |m|^2 now and then, by
    the roundings of R(q) and m, and b_x = sqrt(|m|^2 - h_z^2) takes 0 (about one sample in
    ten here)."""
    rate_dps = np.array([20.0, -13.0, 7.0])
    turn = Rotation.from_rotvec(np.radians(rate_dps) * 0.01 * np.arange(800)[:, None])
    down = turn.inv().apply([0.0, 0.0, 1.0])
    g = np.tile(np.rint(rate_dps * twin.GYRO_LSB_PER_DPS[0]), (800, 1)).astype(int)
    a, m = np.rint(-down * 8192).astype(int), np.rint(down * 300).astype(int)
    dt = np.full(800, DT_US)
    settings = twin.TwinSettings(gyro_fs=0)
    avr = twin.run_on_avr(g, a, m, None, dt, settings, board=board)  # None: all valid
    host = twin.run(g, a, m, None, dt, settings)
    assert_bit_equal(avr, host)


def test_avr_and_twin_agree_with_a_small_beta_at_1khz(emulator, board):
    """beta_q16 = 200 at 1 kHz: bdt = 0x199900, below the range that dt_changed rounds to
    a multiple of 2^16, with its low byte 0 (inc_t_sub's fast path must not take it)."""
    settings = twin.TwinSettings(beta_q16=200)
    _, g, a, m = counts("thesis", 0.5, settings)
    dt = np.full(len(g), 1000)
    avr = twin.run_on_avr(g, a, m, None, dt, settings, board=board)
    host = twin.run(g, a, m, None, dt, settings)
    assert_bit_equal(avr, host)


@pytest.mark.parametrize("sign", [1, -1])
def test_avr_and_twin_agree_with_the_bias_sum_at_its_rail(emulator, board, sign):
    """A level start, then the accelerometer 1 deg off about x: the gradient lies along x,
    |u_v,x| = 1 - 4e-5 rounds to 4096 / 4096 and a batch of eight sums to +-32768, which
    saturates to 32767 one way (bias_step). zeta_q24 = 60000 makes the one count show in
    the bias."""
    n = 40
    tilt = np.radians(1.0) * sign
    a = np.tile(np.rint([0.0, -np.sin(tilt) * 8192, -np.cos(tilt) * 8192]), (n, 1)).astype(int)
    a[0] = (0, 0, -8192)
    g, m = np.zeros((n, 3), int), np.zeros((n, 3), int)
    dt = np.full(n, DT_US)
    settings = twin.TwinSettings(zeta_q24=60000)
    valid = np.zeros(n, bool)
    avr = twin.run_on_avr(g, a, m, valid, dt, settings, board=board)
    host = twin.run(g, a, m, valid, dt, settings)
    assert_bit_equal(avr, host)
    assert np.all(host.gyro_bias_q16[:8] == 0) and host.gyro_bias_q16[8, 0] != 0


@pytest.mark.parametrize("case", ["rail_x_3579us", "rails_1khz"])
def test_avr_and_twin_agree_on_the_normalised_increment_at_its_edges(emulator, board, case):
    """The increment normalised in place (normalised_increment) at the ends of its range.
    rail_x_3579us: kdt is 0xFFFF, so the x rail gives p_x at 32766-32767 units, and with
    the estimate 60 deg off (u_0 = 0.5) and beta_q16 8000 the scale 1 + g exceeds 1: p'_x
    saturates. rails_1khz: all three rails at 1 kHz put |p_v|^2's high word above 0x4000,
    which only the bound of k >= 6 lets through."""
    n = 48
    if case == "rail_x_3579us":
        dt_us, rail, settings = 3579, (32767, 0, 0), twin.TwinSettings(beta_q16=8000)
    else:
        dt_us, rail, settings = 1000, (32767, -32768, 32767), twin.TwinSettings()
    g = np.tile(rail, (n, 1))
    g[0] = 0
    a = np.tile([0, 0, -8192], (n, 1))
    a[0] = np.rint([-np.sin(np.radians(60)) * 8192, 0, -np.cos(np.radians(60)) * 8192])
    m = np.zeros((n, 3), int)
    valid = np.zeros(n, bool)
    dt = np.full(n, dt_us)
    avr = twin.run_on_avr(g, a, m, valid, dt, settings, board=board)
    host = twin.run(g, a, m, valid, dt, settings)
    assert_bit_equal(avr, host)
    assert np.all(host.flags[1:] & ref.FLAG_GYRO_SATURATED)


def test_avr_core_functions_agree_bit_for_bit(emulator, board):
    rng = np.random.default_rng(12)
    n = 4000

    def ops(name, **cols):
        arr = np.zeros(n, twin.MATH_OPS[name][1])
        for k, v in cols.items():
            arr[k] = v
        return arr

    i32 = lambda: rng.integers(-(2**31), 2**31, n)  # noqa: E731
    u32 = np.concatenate([rng.integers(0, 2**32, n - 40, dtype=np.uint64),
                          2 ** np.arange(32, dtype=np.uint64), [0, 1, 2, 3, 2**32 - 1, 5, 6, 7]])
    r = twin.math_on_avr("rsqrt", ops("rsqrt", n=u32), board)
    y, k = twin.rsqrt_q15(u32.astype(np.uint32))
    assert np.array_equal(r["y"], y) and np.array_equal(r["k"], k)
    r = twin.math_on_avr("sqrt", ops("sqrt", n=u32), board)
    assert np.array_equal(r["r"], twin.sqrt_int(u32.astype(np.uint32)))
    yy, xx = i32(), i32()
    yy[:100] = rng.integers(-3, 4, 100)
    xx[:100] = rng.integers(-3, 4, 100)
    r = twin.math_on_avr("atan2", ops("atan2", y=yy, x=xx), board)
    assert np.array_equal(r["r"], twin.atan2_deg_q16(yy, xx))
    s = rng.integers(-32768, 32768, n)
    r = twin.math_on_avr("asin", ops("asin", s=s), board)
    assert np.array_equal(r["r"], twin.asin_deg_q16(s))
    q = Rotation.random(n, random_state=rng).as_quat(scalar_first=True)
    q[:50] = Rotation.from_euler("ZYX", np.column_stack(
        [rng.uniform(-180, 180, 50), rng.choice([-90.0, 90.0, 89.999], 50),
         rng.uniform(-180, 180, 50)]), degrees=True).as_quat(scalar_first=True)
    q30 = np.round(q * 2**30).astype(np.int32)
    dec = rng.integers(-180 * 65536, 180 * 65536, n)
    r = twin.math_on_avr("angles", ops("angles", q=q30, dec=dec), board)
    want = np.vstack([twin.angles_deg_q16(q30[i:i + 1], int(dec[i])) for i in range(n)])
    assert np.array_equal(r["r"], want)
    a16, b16 = rng.integers(-32768, 32768, n), rng.integers(-32768, 32768, n)
    u16 = rng.integers(0, 65536, n)
    assert np.array_equal(twin.math_on_avr("mul_ss", ops("mul_ss", a=a16, b=b16), board)["r"],
                          a16 * b16)
    assert np.array_equal(twin.math_on_avr("mul_su", ops("mul_su", a=a16, b=u16), board)["r"],
                          a16 * u16)
    assert np.array_equal(twin.math_on_avr("mul_uu", ops("mul_uu", a=u16, b=u16[::-1]), board)["r"],
                          u16 * u16[::-1])
    h = rng.integers(-32768, 32768, (n, 3))
    h[:20] = -32768
    asa = rng.integers(0, 256, (n, 3))
    r = twin.math_on_avr("axes", ops("axes", h=h, asa=asa), board)
    assert np.array_equal(r["chip"], twin.ak8963_to_chip(h))
    assert np.array_equal(r["body"], twin.chip_to_body(twin.ak8963_to_chip(h)))
    assert np.array_equal(r["adj"].ravel(), twin.asa_adjust(h.ravel(), asa.ravel()))


def test_avr_calibration_agrees_bit_for_bit(emulator, board):
    """calibration_apply, assembly on the AVR (core/avr/calibration_avr.S) against the C++
    on the host: random and extreme counts, offsets and matrices (rows kept within
    calibration_valid's sum |m| < 4), with and without g-sensitivity."""
    rng = np.random.default_rng(21)
    n = 3000
    rec = np.zeros(n, twin.CAL_RECORD)
    for name in ("accel_m", "mag_m"):
        m = rng.integers(-32768, 32768, (n, 9))
        m[: n // 3] = np.where(rng.random((n // 3, 9)) < 0.5, 0, 16384) + rng.integers(-400, 400, (n // 3, 9))
        rows = m.reshape(n, 3, 3)
        over = np.abs(rows).sum(axis=2, keepdims=True)
        rows = np.where(over >= 4 * 16384, rows * (4 * 16384 - 1) // over, rows)
        rec[name] = rows.reshape(n, 9)
    extreme = np.array([-32768, -32767, -1, 0, 1, 32766, 32767])
    for name in ("gyro_bias", "accel_offset", "mag_offset", "accel", "gyro", "mag"):
        v = rng.integers(-32768, 32768, (n, 3))
        pick = rng.random((n, 3)) < 0.2
        v[pick] = rng.choice(extreme, pick.sum())
        rec[name] = v
    rec["gsens_q16"] = rng.integers(-4199, 4200, (n, 9))
    rec["gsens_q16"][: n // 4] = 0
    rec["has_gsens"] = np.any(rec["gsens_q16"] != 0, axis=1)
    want = twin.calibrate(rec)
    assert np.any(want == 32767) and np.any(want == -32768)  # the saturations are exercised
    got = twin.math_on_avr("calibrate", rec, board)
    for i, part in enumerate(("accel", "gyro", "mag")):
        bad = np.flatnonzero(np.any(got[part] != want[:, 3 * i:3 * i + 3], axis=1))
        assert bad.size == 0, f"{part} differs first at record {bad[:1]}"
    # calibration_apply_body, the app's step: big-endian counts in, body axes out. On the
    # host it is calibrate's accel and gyro in body axes; on the AVR its own assembly.
    body = twin.calibrate_body(rec)
    assert np.array_equal(body[:, :3], twin.chip_to_body(want[:, :3]))
    assert np.array_equal(body[:, 3:], twin.chip_to_body(want[:, 3:6]))
    assert np.any(want[:, [1, 2, 4, 5]] == -32768)  # body axes' saturated negation exercised
    got = twin.math_on_avr("calibrate_body", rec, board)
    for i, part in enumerate(("accel", "gyro")):
        bad = np.flatnonzero(np.any(got[part] != body[:, 3 * i:3 * i + 3], axis=1))
        assert bad.size == 0, f"body {part} differs first at record {bad[:1]}"
