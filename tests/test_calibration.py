"""Calibration and declination (docs/calibration.md).

Host tests (`host`): the error injection and the calibration scenarios; the firmware's own
command parser and calibration arithmetic (firmware/core, compiled with the host compiler)
against the host's quantization and `BoardCalibration.apply`; the fits on synthetic
captures (the sensor model quantized by counts.py, no emulator); bad captures; the WMM
declination against the `ahrs` package's independent WMM.

Emulator tests (`emu`, on the Uno): a raw chip's injected errors are recovered through the
real firmware's RAW stream, written with `cal ...`, read back with `get cal ...`, saved and
found again after a reboot; a bad capture writes nothing; `restore` goes back one save; the
check flight's tilt and heading error before and after; the CLI; the port path on the
emulator's pty.

Tolerances (docs/calibration.md, "Measured recovery"): gyro bias 0.01 deg/s, accelerometer
offset 1 mg and matrix 0.2 % (0.002 per term), g-sensitivity 10 % of its largest term,
hard iron 0.5 uT, soft iron 1 % (0.01 per term).
"""

from __future__ import annotations

import ctypes
import datetime
import json
import shutil
import subprocess
import time
from dataclasses import replace

import numpy as np
import pytest

from fixahrs.cal_sim import SimBoard, build_script, injected, raw_sensor_errors
from fixahrs.calibrate import (CalibrateOptions, Rejected, SimTarget, calibrate, check_flight,
                               restore)
from fixahrs.calibration import (AXIS_NAMES, READBACK_LINES, BoardCalibration, Capture,
                                 GyroLimits, axis_unit, coverage_gaps, e5_from_q14, fit_accel,
                                 fit_gyro, fit_mag, q14_from_e5)
from fixahrs.counts import ak_counts, mpu_counts
from fixahrs.declination import declination
from fixahrs.errors import FatalError
from fixahrs.frames import body_to_chip
from fixahrs.paths import repo_root
from fixahrs.sensors import SensorErrors, SensorModel, sensor_rows
from fixahrs.trajectory import (SIX_POSITION_AXES, SIX_POSITIONS, AngleMotion, MagField,
                                Scenario, truth)

TOL_GYRO_BIAS_DPS = 0.01
TOL_ACCEL_OFFSET_G = 0.001
TOL_ACCEL_MATRIX = 0.002
TOL_GSENS_REL = 0.10
TOL_HARD_IRON_UT = 0.5
TOL_SOFT_IRON = 0.01
ASA = (176, 180, 166)  # the emulator's AK8963 fuse ROM


# --- host: the model ----------------------------------------------------------------------

@pytest.mark.host
def test_injected_matrix_and_g_sensitivity_closed_form():
    z = SensorErrors.ideal()
    g = np.array([[1.02, 0.01, -0.005], [0.003, 0.97, 0.004], [-0.002, 0.006, 1.01]])
    gs = np.array([[0.1, -0.2, 0.3], [0.05, 0.0, -0.1], [0.2, 0.1, 0.0]])
    e = replace(z, gyro=replace(z.gyro, bias_dps=(1.0, -2.0, 0.5),
                                g_sensitivity_dps_per_g=tuple(gs.ravel())),
                accel=replace(z.accel, bias_g=(0.05, -0.03, 0.02), matrix=tuple(g.ravel())),
                mag=replace(z.mag, bias_ut=(10.0, -20.0, 5.0), matrix=tuple(g.T.ravel())))
    tr = truth("aerobatic", 2.0, 100.0)
    rows = SensorModel(e).rows(tr)
    f = body_to_chip(tr.accel_body_g)
    w = body_to_chip(np.degrees(tr.rate_body_rads))
    b = body_to_chip(tr.mag_body_ut)
    assert np.allclose(rows[:, 1:4], w + [1.0, -2.0, 0.5] + f @ gs.T, atol=1e-12)
    assert np.allclose(rows[:, 4:7], f @ g.T + [0.05, -0.03, 0.02], atol=1e-12)
    assert np.allclose(rows[:, 7:10], b @ g + [10.0, -20.0, 5.0], atol=1e-12)
    # defaults unchanged: no matrix, no g-sensitivity, and ideal() stays ideal
    assert SensorErrors().accel.matrix is None and not any(SensorErrors().gyro.g_sensitivity_dps_per_g)
    assert np.allclose(SensorModel(z).rows(tr)[:, 4:7], f, atol=1e-15)


@pytest.mark.host
def test_six_position_scenario_holds_each_axis_still():
    tr = truth("six-position", SIX_POSITIONS.duration_s(), 100.0)
    f = body_to_chip(tr.accel_body_g)
    for axis, (t0, t1) in zip(SIX_POSITION_AXES, SIX_POSITIONS.hold_windows_s()):
        hold = (tr.t_s >= t0) & (tr.t_s <= t1)
        assert np.allclose(f[hold], axis_unit(axis), atol=1e-12), axis
        assert np.abs(tr.rate_body_rads[hold]).max() < 1e-12
    assert set(SIX_POSITION_AXES) == set(AXIS_NAMES)
    assert np.degrees(np.abs(tr.rate_body_rads)).max() < 200  # well inside +-500 dps


@pytest.mark.host
def test_tumble_sweeps_the_sphere():
    tr = truth("tumble", 30.0, 100.0)
    assert coverage_gaps(tr.mag_body_ut) <= 0.10
    assert np.degrees(np.abs(tr.rate_body_rads)).max() < 250


# --- host: the firmware's parser and arithmetic, compiled for the host ----------------------

SHIM = r"""
#include <string.h>
#include "core/command.h"
#include "core/calibration.h"
using namespace fx;
static void load(const int16_t* v, Calibration* c) {
  memcpy(c->gyro_bias_mdps, v, 6); memcpy(c->gyro_gsens_mdps_g, v + 3, 18);
  memcpy(c->accel_offset_e4g, v + 12, 6); memcpy(c->accel.m, v + 15, 18);
  memcpy(c->mag_offset_cut, v + 24, 6); memcpy(c->mag.m, v + 27, 18);
}
static void store(const Calibration& c, int16_t* v) {
  memcpy(v, c.gyro_bias_mdps, 6); memcpy(v + 3, c.gyro_gsens_mdps_g, 18);
  memcpy(v + 12, c.accel_offset_e4g, 6); memcpy(v + 15, c.accel.m, 18);
  memcpy(v + 24, c.mag_offset_cut, 6); memcpy(v + 27, c.mag.m, 18);
}
extern "C" int shim_command(const char* line, int16_t* cal, char* reply) {
  static Settings s;
  load(cal, &s.cal);
  CommandResult r = command_execute(line, (uint8_t)strlen(line), &s);
  store(s.cal, cal);
  strcpy(reply, r.text);
  return r.ok;
}
extern "C" void shim_apply(const int16_t* cal, uint8_t gfs, uint8_t afs, int n,
                           int16_t* a, int16_t* g, int16_t* m) {
  Calibration c;
  load(cal, &c);
  CalibrationCounts k;
  calibration_prepare(c, gfs, afs, &k);
  for (int i = 0; i < n; ++i) calibration_apply(c, k, a + 3 * i, g + 3 * i, m + 3 * i);
}
"""
FIELDS = ("gyro_bias_mdps", "gyro_gsens_mdps_g", "accel_offset_e4g", "accel_m_q14",
          "mag_offset_cut", "mag_m_q14")


@pytest.fixture(scope="module")
def firmware_core(tmp_path_factory):
    """firmware/core's command.cpp and calibration.cpp (with the fx_math.cpp it uses) as a
    host library with a C shim."""
    cxx = shutil.which("g++")
    assert cxx, "g++ is needed (it builds the host twin too)"
    d = tmp_path_factory.mktemp("core")
    (d / "shim.cpp").write_text(SHIM)
    fw = repo_root() / "firmware"
    lib = d / "libshim.so"
    subprocess.run([cxx, "-O1", "-fPIC", "-shared", "-std=gnu++11", f"-I{fw}",
                    str(d / "shim.cpp"), str(fw / "core/command.cpp"),
                    str(fw / "core/calibration.cpp"), str(fw / "core/fx_math.cpp"),
                    "-o", str(lib)], check=True,
                   capture_output=True)
    return ctypes.CDLL(str(lib))


def _flat(c: BoardCalibration) -> np.ndarray:
    return np.array([v for name in FIELDS for v in getattr(c, name)], dtype=np.int16)


def _unflat(v) -> BoardCalibration:
    out, i = {}, 0
    for name, n in zip(FIELDS, (3, 9, 3, 9, 3, 9)):
        out[name] = tuple(int(x) for x in v[i:i + n])
        i += n
    return BoardCalibration(**out)


def _run_lines(core, lines, start: BoardCalibration = BoardCalibration()):
    v = _flat(start)
    replies = []
    for line in lines:
        buf = ctypes.create_string_buffer(100)
        ok = core.shim_command(line.encode(), v.ctypes.data_as(ctypes.POINTER(ctypes.c_int16)),
                               buf)
        replies.append((bool(ok), buf.value.decode()))
    return _unflat(v), replies


@pytest.mark.host
def test_cal_lines_and_readback_match_the_firmware_parser(firmware_core):
    """For random calibrations, the lines the host sends give the firmware exactly the
    integers the host predicts, and the firmware's `get cal` answers parse back to them."""
    rng = np.random.default_rng(7)
    for _ in range(40):
        want = BoardCalibration().with_gyro(rng.uniform(-30, 30, 3)).with_accel(
            rng.uniform(-3, 3, 3), np.eye(3) + rng.uniform(-0.9, 0.9, (3, 3)),
            rng.uniform(-1, 1, (3, 3))).with_mag(rng.uniform(-300, 300, 3),
                                                   np.eye(3) + rng.uniform(-0.6, 0.6, (3, 3)))
        got, replies = _run_lines(firmware_core, want.lines())
        assert all(ok for ok, _ in replies), replies
        assert got == want
        _, answers = _run_lines(firmware_core, READBACK_LINES, got)
        assert all(ok for ok, _ in answers)
        assert BoardCalibration.from_readback([t[3:] for _, t in answers]) == want
    # the Q1.14 <-> five-decimal maps are the firmware's and invert each other
    for q in range(-32768, 32768, 7):
        assert q14_from_e5(e5_from_q14(q)) == q


@pytest.mark.host
def test_apply_is_the_firmware_arithmetic_bit_for_bit(firmware_core):
    rng = np.random.default_rng(3)
    for gfs, afs in ((0, 0), (1, 1), (3, 2)):
        cal = BoardCalibration().with_gyro(rng.uniform(-5, 5, 3)).with_accel(
            rng.uniform(-0.2, 0.2, 3), np.eye(3) + rng.uniform(-0.05, 0.05, (3, 3)),
            rng.uniform(-1, 1, (3, 3))).with_mag(rng.uniform(-60, 60, 3),
                                                 np.eye(3) + rng.uniform(-0.1, 0.1, (3, 3)))
        n = 5000
        a = rng.integers(-32768, 32768, (n, 3)).astype(np.int16)
        g = rng.integers(-32768, 32768, (n, 3)).astype(np.int16)
        m = rng.integers(-32768, 32768, (n, 3)).astype(np.int16)
        want = cal.apply(gfs, afs, a, g, m)
        fa, fg, fm = a.copy(), g.copy(), m.copy()
        p = lambda x: x.ctypes.data_as(ctypes.POINTER(ctypes.c_int16))  # noqa: E731
        firmware_core.shim_apply(p(_flat(cal)), gfs, afs, n, p(fa), p(fg), p(fm))
        for mine, theirs in zip(want, (fa, fg, fm)):
            assert np.array_equal(mine, theirs)


# --- host: fits on synthetic captures -------------------------------------------------------

def synthetic(scenario, seconds: float, errors, seed: int = 0, rate_hz: float = 100.0,
              field: MagField = MagField()) -> Capture:
    """What the board would stream: the sensor model's rows sampled at rate_hz, quantized by
    counts.py at +-500 dps / +-4 g (the firmware's defaults) and the emulator's ASA."""
    rows = np.vstack(list(sensor_rows(scenario, seconds, errors, seed, mag_field=field)))
    rows = rows[::int(round(1000 / rate_hz))]
    mpu = mpu_counts(rows, 1, 1)
    mag, hofl = ak_counts(rows[:, 7:10], ASA)
    return Capture(t_s=rows[:, 0], accel_counts=mpu[:, 0:3].astype(np.int64),
                   gyro_counts=mpu[:, 4:7].astype(np.int64), mag_raw=mag.astype(np.int64),
                   mag_flags=np.where(hofl, 5, 1), gyro_fs=1, accel_fs=1, asa=ASA,
                   rate_hz=rate_hz)


@pytest.fixture(scope="module")
def raw_errors():
    return raw_sensor_errors(5)


@pytest.mark.host
def test_synthetic_fits_recover_the_injected_errors(raw_errors):
    t = injected(raw_errors)
    acc = fit_accel(synthetic("six-position", SIX_POSITIONS.duration_s(), raw_errors))
    assert acc.accepted, acc.reasons
    assert np.abs(acc.offset_g - t["accel_offset_g"]).max() < TOL_ACCEL_OFFSET_G
    assert np.abs(acc.matrix - t["accel_matrix"]).max() < TOL_ACCEL_MATRIX
    gs_err = np.abs(acc.gsens_dps_g - t["gsens_dps_g"]).max()
    assert gs_err < TOL_GSENS_REL * np.abs(t["gsens_dps_g"]).max()
    mag = fit_mag(synthetic("tumble", 30.0, raw_errors, 1), 50.0)
    assert mag.accepted, mag.reasons
    assert np.abs(mag.hard_iron_ut - t["hard_iron_ut"]).max() < TOL_HARD_IRON_UT
    assert np.abs(mag.soft_iron - t["soft_iron"]).max() < TOL_SOFT_IRON
    board = BoardCalibration().with_accel(acc.offset_g, acc.matrix, acc.gsens_dps_g)
    gyro = fit_gyro(synthetic("tilted", 51.0, raw_errors, 2), board=board)
    assert gyro.accepted and gyro.gsens_removed
    assert np.abs(gyro.bias_dps - t["gyro_bias_dps"]).max() < TOL_GYRO_BIAS_DPS


@pytest.mark.host
def test_unfittable_captures_say_what_is_missing(raw_errors):
    with pytest.raises(FatalError, match=r"too short: 1000 samples .* 5000 needed"):
        fit_gyro(synthetic("static", 10.0, raw_errors))
    cut = synthetic("six-position", 20.0, raw_errors)  # stops in the -y hold
    with pytest.raises(FatalError, match=r"missing accelerometer positions: \+x up, -x up, "
                                         r"-y up \(\d+ still samples\)"):
        fit_accel(cut)
    with pytest.raises(FatalError, match="too still: the field barely moved"):
        fit_mag(synthetic("static", 10.0, raw_errors), 50.0)
    yaw_only = Scenario("yaw only", "level, turning", yaw=AngleMotion(rate_dps=90.0))
    with pytest.raises(FatalError, match="turned about one axis only"):
        fit_mag(synthetic(yaw_only, 10.0, raw_errors), 50.0)


@pytest.mark.host
def test_quality_figures_reject_a_bad_fit(raw_errors):
    moving = fit_gyro(synthetic("thesis", 51.0, raw_errors))  # it was not still
    assert not moving.accepted and any("moved" in r for r in moving.reasons)
    wrong_f = fit_mag(synthetic("tumble", 30.0, raw_errors), 25.0)  # F is half the field
    assert not wrong_f.accepted and any("raw field strength" in r for r in wrong_f.reasons)


@pytest.mark.host
def test_script_pacing():
    data, entries, seconds = build_script(["cal gyro 1.000 2.000 3.000", "save", "get cal gyro"])
    assert [e.line for e in entries] == ["id", "cal gyro 1.000 2.000 3.000", "save", "id",
                                         "get cal gyro"]
    assert data.count(b"\n") == len(entries) and set(data) <= set(b"\r\n" + bytes(range(32, 127)))
    assert seconds > 0.25 + 0.5
    with pytest.raises(FatalError, match="48 characters"):
        build_script(["cal accel-row 0 1.00000 1.00000 1.00000 1.00000 1.0"])


# --- host: declination ------------------------------------------------------------------------

@pytest.mark.host
@pytest.mark.parametrize("lat,lon,alt_km", [(50.45, 30.52, 0.0), (51.48, -0.01, 0.1),
                                             (-33.87, 151.21, 0.0), (64.1, -21.9, 1.0),
                                             (-54.8, -68.3, 0.0)])
def test_declination_agrees_with_ahrs_wmm(lat, lon, alt_km):
    from ahrs.utils import WMM

    # ahrs 0.4.0 computes some decimal years oddly late in a year (2026-12-13 comes out as
    # 2027.0); mid-year the two agree to a day's secular variation.
    day = datetime.date(2026, 7, 2)
    d = declination(lat, lon, day, alt_km)
    w = WMM(latitude=lat, longitude=lon, height=alt_km, date=day)
    assert abs(d.declination_deg - w.D) < 0.005  # half of what `set decl` keeps
    assert abs(d.field_ut - w.F / 1000.0) < 0.001
    assert d.command == f"set decl {d.declination_deg:.2f}"


@pytest.mark.host
def test_declination_refuses_what_the_wmm_cannot_answer():
    with pytest.raises(FatalError, match="outside WMM-2025's validity"):
        declination(50.45, 30.52, datetime.date(2031, 1, 1))
    with pytest.raises(FatalError, match="blackout zone"):
        declination(86.0, 150.0, datetime.date(2026, 6, 1))
    assert declination(80.0, -70.0, datetime.date(2026, 1, 1)).caution


# --- emulator: the whole procedure on the Uno ---------------------------------------------------

@pytest.fixture(scope="module")
def chain(emulator, tmp_path_factory):
    """accel, gyro and mag calibrated in turn on one emulated Uno with a raw chip (seed 3)."""
    board = SimBoard("uno", seed=3, emulator=emulator, workdir=tmp_path_factory.mktemp("chain"))
    target = SimTarget(board)
    reports = {k: calibrate(k, target, CalibrateOptions(gyro_samples=2000))
               for k in ("accel", "gyro", "mag")}
    yield board, target, reports
    board.close()


def test_emulated_board_recovers_injected_errors(chain):
    board, _, r = chain
    t = injected(board.errors)
    acc, gyro, mag = (r[k]["fit"] for k in ("accel", "gyro", "mag"))
    assert all(r[k]["accepted"] and r[k]["saved"] for k in r)
    assert np.abs(np.array(acc["offset_g"]) - t["accel_offset_g"]).max() < TOL_ACCEL_OFFSET_G
    assert np.abs(np.array(acc["matrix"]) - t["accel_matrix"]).max() < TOL_ACCEL_MATRIX
    assert np.abs(np.array(acc["gsens_dps_g"]) - t["gsens_dps_g"]).max() \
        < TOL_GSENS_REL * np.abs(t["gsens_dps_g"]).max()
    # gyro ran after accel: the board's Gs was taken out, the bias is the zero-g one. So it
    # carries the error of that Gs times the 1 g the resting board felt (up to 0.3 (deg/s)/g
    # on a raw chip, its 2-3 % error alone is 0.006-0.009 deg/s) on top of its own noise.
    assert gyro["gsens_removed"]
    gs_err = np.array(acc["gsens_dps_g"]).reshape(3, 3) - np.reshape(t["gsens_dps_g"], (3, 3))
    allowed = TOL_GYRO_BIAS_DPS + np.linalg.norm(gs_err, axis=1)
    assert np.all(np.abs(np.array(gyro["bias_dps"]) - t["gyro_bias_dps"]) < allowed)
    assert np.abs(np.array(mag["hard_iron_ut"]) - t["hard_iron_ut"]).max() < TOL_HARD_IRON_UT
    assert np.abs(np.array(mag["soft_iron"]) - t["soft_iron"]).max() < TOL_SOFT_IRON


def test_board_holds_what_was_sent_after_a_reboot(chain):
    """Each write was read back equal before `save`; a fresh run (a new boot from the saved
    EEPROM) answers `get cal` with the whole calibration, quantized as predicted."""
    board, _, r = chain
    want = BoardCalibration.from_dict(r["mag"]["after"])
    for k in r:
        w = r[k]["write"]
        assert w["readback_matches"] and w["rebooted_readback_matches"]
        assert BoardCalibration.from_dict(w["readback"]) == BoardCalibration.from_dict(r[k]["after"])
    replies = board.run(list(READBACK_LINES)).replies
    assert all(x.ok for x in replies)
    assert BoardCalibration.from_readback([x.text for x in replies]) == want
    assert want == BoardCalibration().with_accel(
        r["accel"]["fit"]["offset_g"], r["accel"]["fit"]["matrix"],
        r["accel"]["fit"]["gsens_dps_g"]).with_gyro(r["gyro"]["fit"]["bias_dps"]).with_mag(
        r["mag"]["fit"]["hard_iron_ut"], r["mag"]["fit"]["soft_iron"])


def test_check_flight_before_and_after(chain):
    board, _, r = chain
    after = BoardCalibration.from_dict(r["mag"]["after"])
    c = check_flight(board, BoardCalibration(), after, "tilted", 15.0)
    for part in [c["reference"]] + ([c["board"]] if c["board"] else []):
        assert part["before"]["tilt_deg"]["rms"] > 5.0
        assert part["before"]["heading_deg"]["rms"] > 10.0
        assert part["after"]["tilt_deg"]["max"] < 0.3
        assert part["after"]["heading_deg"]["max"] < 0.5


@pytest.mark.parametrize("kind,opts,message", [
    ("gyro", dict(sim_seconds=5.0), r"gyro capture is too short: \d+ samples .* 5000 needed"),
    ("accel", dict(sim_seconds=19.0), r"missing accelerometer positions: \+x up, -x up, -y up"),
    ("mag", dict(sim_scenario="static", sim_seconds=5.0), "magnetometer capture is too still: the field barely moved"),
])
def test_bad_capture_writes_nothing(chain, kind, opts, message):
    board, target, _ = chain
    before = board.eeprom.read_bytes()
    runs = board.runs
    with pytest.raises(FatalError, match=message):
        calibrate(kind, target, CalibrateOptions(**opts))
    assert board.runs == runs + 1  # the capture only: no write, no save
    assert board.eeprom.read_bytes() == before


def test_rejected_fit_is_not_written(chain):
    board, target, _ = chain
    before = board.eeprom.read_bytes()
    strict = CalibrateOptions(gyro_samples=300, gyro_limits=GyroLimits(min_samples=300,
                                                                       sem_dps=1e-6))
    with pytest.raises(Rejected, match="standard error of the mean") as e:
        calibrate("gyro", target, strict)
    assert e.value.report["accepted"] is False and not e.value.report["written"]
    assert board.eeprom.read_bytes() == before


def test_restore_goes_back_one_save(chain):
    """After accel, gyro and mag were saved, `restore` + `save` brings back the image saved
    before mag's: accel and gyro kept, no hard or soft iron."""
    board, target, r = chain
    out = restore(target)
    got = BoardCalibration.from_dict(out["after"])
    assert got == BoardCalibration.from_dict(r["gyro"]["after"])
    assert got.mag_m_q14 == BoardCalibration().mag_m_q14
    # and back again: the image just replaced is now the backup
    again = restore(target)
    assert BoardCalibration.from_dict(again["after"]) == BoardCalibration.from_dict(
        r["mag"]["after"])


# --- emulator: the command line -----------------------------------------------------------------

def test_cli_gyro_and_declination_on_the_emulated_board(emulator, tmp_path):
    from typer.testing import CliRunner

    from fixahrs import cli

    eeprom = tmp_path / "eeprom.bin"
    backup = tmp_path / "backup.json"
    run = CliRunner().invoke(cli.app, ["calibrate", "gyro", "--sim", "uno", "--samples", "2000",
                                       "--seed", "4", "--eeprom", str(eeprom), "--backup",
                                       str(backup), "--json"])
    assert run.exit_code == 0, run.output
    rep = json.loads(run.stdout)
    assert rep["accepted"] and rep["saved"] and rep["sim"]["bias_error_dps"] < TOL_GYRO_BIAS_DPS
    assert json.loads(backup.read_text())["calibration"] == BoardCalibration().as_dict()
    run = CliRunner().invoke(cli.app, ["declination", "--lat", "50.45", "--lon", "30.52",
                                       "--date", "2026-12-13", "--sim", "uno", "--eeprom",
                                       str(eeprom), "--json"])
    assert run.exit_code == 0, run.output
    rep = json.loads(run.stdout)
    assert rep["command"] == "set decl 8.55" and rep["board"]["board_decl_deg"] == 8.55
    run = CliRunner().invoke(cli.app, ["calibrate", "gyro", "--sim", "uno", "--samples", "500",
                                       "--sim-seconds", "3"])
    assert run.exit_code == 2 and "too short" in run.output


def test_port_path_on_the_emulated_pty(emulator, tmp_path):
    """`calibrate gyro --port` on the emulator's pty (a real board's path: prompts, capture,
    write, read back, save, backup file), then `calibrate restore --port`."""
    from typer.testing import CliRunner

    from fixahrs import cli
    from fixahrs.boards import board as lookup_board
    from fixahrs.build import ensure_firmware

    help_text = subprocess.run([str(emulator), "--help"], capture_output=True, text=True)
    if "--pty-link" not in help_text.stdout + help_text.stderr:
        pytest.skip("the emulator has no --pty-link")
    errors = raw_sensor_errors(6)
    from fixahrs import fxin
    fxin.write_input(tmp_path / "in.fxin", sensor_rows("static", 60.0, errors, 6))
    eeprom, link = tmp_path / "eeprom.bin", tmp_path / "port"
    proc = subprocess.Popen(
        [str(emulator), "--mcu", lookup_board("uno").mcu, "--elf", str(ensure_firmware("uno")),
         "--seconds", "0", "--realtime", "--pty-idle", "3", "--pty-link", str(link),
         "--input", str(tmp_path / "in.fxin"), "--eeprom", str(eeprom)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        end = time.monotonic() + 10
        while not link.exists():
            assert proc.poll() is None and time.monotonic() < end, proc.stderr.read()
            time.sleep(0.02)
        backup = tmp_path / "backup.json"
        run = CliRunner().invoke(cli.app, ["calibrate", "gyro", "--port", str(link),
                                           "--samples", "600", "--backup", str(backup),
                                           "--json"], input="\n")
        assert run.exit_code == 0, run.output
        rep = json.loads(run.stdout.strip().splitlines()[-1])
        assert rep["saved"] and rep["write"]["readback_matches"]
        # level and still: the bias is the injected one plus Gs along z (none corrected)
        t = injected(errors)
        want = t["gyro_bias_dps"] + t["gsens_dps_g"][:, 2]
        assert np.abs(np.array(rep["fit"]["bias_dps"]) - want).max() < 0.02
        assert json.loads(backup.read_text())["board"].startswith("fixahrs")
        run = CliRunner().invoke(cli.app, ["calibrate", "restore", "--port", str(link)])
        assert run.exit_code == 2 and "no valid backup" in run.output  # only one save so far
    finally:
        proc.terminate()
        proc.wait(timeout=10)
