"""Replay (issue 5): recordings played through the emulated board.

Host tests (`host`): the CSV reader's names, units and errors, the frame conventions
against the physical meaning frames.md gives them, the count <-> physical round trip of
captures, the settings image against the firmware's own encoder compiled for the host.
Emulator tests (`emu`, through the conftest fixtures): the CSV path against the built-in
scenario path, the three conventions, timing, saturation, drops, capture replay bit for bit,
the settings image booting the board, and the issue's done-when run.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import shutil
import subprocess
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from typer.testing import CliRunner

from fixahrs import cli, counts, protocol, recording, settings_image
from fixahrs.build import ensure_firmware
from fixahrs.checks import RawFrames
from fixahrs.emulator import EmuOptions, run_emulator
from fixahrs.errors import FatalError
from fixahrs.frames import chip_to_body
from fixahrs.paths import repo_root
from fixahrs.replay import ReplayConfig, choose_rate, run_replay, smallest_range
from fixahrs.sensors import SensorErrors, SensorModel
from fixahrs.settings_image import Settings
from fixahrs.trajectory import AngleMotion, Scenario, truth_at

EMU_TIMEOUT_S = 300
HEADER_NED = ("t_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_g,accel_y_g,accel_z_g,"
              "mag_x_ut,mag_y_ut,mag_z_ut")
# The done-when motion: body rates up to 390 dps (roll), pitch +-50, turning.
FAST = Scenario("fast", "rates up to ~390 dps", yaw=AngleMotion(rate_dps=60.0),
                pitch=AngleMotion(amp_deg=50.0, freq_hz=0.25),
                roll=AngleMotion(amp_deg=130.0, freq_hz=0.42, phase_deg=30.0), ramp_s=2.0)


# --- helpers ------------------------------------------------------------------------------


def motion(scenario, t, seed=1, errors=None, rate_hz=100.0):
    """Truth and noisy body-axis (NED) samples of a scenario at times t."""
    tr = truth_at(scenario, np.asarray(t, dtype=float))
    rows = SensorModel(errors if errors is not None else SensorErrors(), seed=seed,
                       row_rate_hz=rate_hz, output_rate_hz=rate_hz).rows(tr)
    return tr, {"gyro": chip_to_body(rows[:, 1:4]), "accel": chip_to_body(rows[:, 4:7]),
                "mag": chip_to_body(rows[:, 7:10]), "temp": rows[:, 10]}


def write_file(path, header, columns, fmt=repr):
    """header: the names; columns: arrays (n,) or (n, k) in the same order, flattened."""
    cols = [np.asarray(c, dtype=float).reshape(len(columns[0]), -1) for c in columns]
    data = np.hstack(cols)
    with open(path, "w") as f:
        f.write(header + "\n")
        for r in data:
            f.write(",".join(fmt(float(v)) for v in r) + "\n")
    return Path(path)


def write_ned(path, t, s, extra_header="", extra=()):
    header = HEADER_NED + ",temp_c" + extra_header
    return write_file(path, header, [t, s["gyro"], s["accel"], s["mag"], s["temp"], *extra])


def irregular_times(n, mean_dt=0.01, spread=0.3, seed=2):
    rng = np.random.default_rng(seed)
    return np.cumsum(mean_dt * (1.0 + rng.uniform(-spread, spread, n))) - mean_dt


def replay(tmp_path, board, emulator, path, name="run", **kw):
    cfg = ReplayConfig(input=Path(path), board=board, elf=ensure_firmware(board),
                       emulator=emulator, timeout_s=EMU_TIMEOUT_S, **kw)
    keep = tmp_path / f"{name}-{board}"
    return run_replay(cfg, out_csv=keep / "out.csv", keep_dir=keep), keep


def replay_raw(keep):
    """RAW frames of a kept replay run."""
    msgs, _ = protocol.read_all((keep / "uart.bin").read_bytes())
    return RawFrames.from_messages(msgs)


def counts_by_row(keep):
    """{file row: (accel, gyro, temp, mag)} of a kept replay run, from --out's rows and the
    RAW frames with the same t_us."""
    raw = replay_raw(keep)
    by_t = {int(t // 1000): i for i, t in enumerate(raw.t_ns)}
    out = {}
    with open(keep / "out.csv") as f:
        for r in csv.DictReader(f):
            i = by_t[int(r["t_us"])]
            out[int(r["row"])] = (tuple(raw.accel[i]), tuple(raw.gyro[i]), int(raw.temp[i]),
                                  tuple(raw.mag[i]))
    return out


# --- the settings image -------------------------------------------------------------------

ENCODER_MAIN = r"""
#include <cstdio>
#include <cstdlib>
#include "core/settings.h"
// argv: rate gyro_fs accel_fs beta zeta decl baud gyro_bias_z mag_m_11
int main(int argc, char** argv) {
  fx::Settings s;
  if (argc > 9) {
    s.rate_hz = atoi(argv[1]); s.gyro_fs = atoi(argv[2]); s.accel_fs = atoi(argv[3]);
    s.beta_q16 = atoi(argv[4]); s.zeta_q24 = atoi(argv[5]); s.decl_cdeg = atoi(argv[6]);
    s.baud = strtoul(argv[7], 0, 10); s.cal.gyro_bias_mdps[2] = atoi(argv[8]);
    s.cal.mag.m[4] = atoi(argv[9]);
  }
  uint8_t img[fx::kSettingsImage];
  fx::settings_encode(s, img);
  for (size_t i = 0; i < sizeof img; ++i) printf("%02x", img[i]);
  printf("\n");
  fx::Settings back;
  printf("%d\n", fx::settings_decode(img, &back) ? 1 : 0);
}
"""


@pytest.fixture(scope="module")
def firmware_encoder(tmp_path_factory):
    """firmware/core/settings.cpp built with the host compiler (the core is portable)."""
    cxx = shutil.which("g++") or shutil.which("c++")
    assert cxx, "a host C++ compiler is needed to check the image against the firmware"
    d = tmp_path_factory.mktemp("settings")
    main = d / "main.cpp"
    main.write_text(ENCODER_MAIN)
    core = repo_root() / "firmware" / "core"
    sources = [str(core / n)
               for n in ("settings.cpp", "crc16.cpp", "calibration.cpp", "fx_math.cpp")
               if (core / n).exists()]
    exe = d / "encode"
    subprocess.run([cxx, "-std=c++17", "-O1", f"-I{repo_root() / 'firmware'}", str(main),
                    *sources, "-o", str(exe)], check=True, capture_output=True)

    def encode(*args):
        out = subprocess.run([str(exe), *map(str, args)], check=True, capture_output=True,
                             text=True).stdout.split()
        return bytes.fromhex(out[0]), out[1] == "1"
    return encode


@pytest.mark.host
def test_settings_image_is_the_firmwares(firmware_encoder):
    image, ok = firmware_encoder()
    assert ok and image == settings_image.encode(Settings())
    assert len(image) == settings_image.IMAGE_BYTES
    s = dataclasses.replace(Settings(), rate_hz=250, gyro_fs=3, accel_fs=0, beta_q16=1234,
                            zeta_q24=7, decl_cdeg=-4321, baud=1000000,
                            gyro_bias_mdps=(0, 0, -5),
                            mag_m_q14=(16384, 0, 0, 0, -20000, 0, 0, 0, 16384))
    image, ok = firmware_encoder(250, 3, 0, 1234, 7, -4321, 1000000, -5, -20000)
    assert ok and image == settings_image.encode(s)
    assert settings_image.decode(image) == s


@pytest.mark.host
def test_settings_image_refuses_what_the_firmware_would():
    assert settings_image.decode(settings_image.encode(Settings())) == Settings()
    image = bytearray(settings_image.encode(Settings()))
    image[-1] ^= 1
    assert settings_image.decode(bytes(image)) is None  # CRC
    image = bytearray(settings_image.encode(Settings()))
    image[2] = settings_image.VERSION + 1
    assert settings_image.decode(bytes(image)) is None
    for bad in (dict(rate_hz=300), dict(gyro_fs=4), dict(decl_cdeg=18001), dict(baud=300)):
        with pytest.raises(FatalError):
            settings_image.encode(dataclasses.replace(Settings(), **bad))
    assert settings_image.RATES_HZ == (10, 20, 25, 40, 50, 100, 125, 200, 250, 500, 1000)
    assert settings_image.command_lines(Settings(rate_hz=200, gyro_fs=3, accel_fs=1)) == \
        ["set rate 200", "set gyro 2000"]


def _boot(emulator, board, elf, **kw):
    d = Path(kw.pop("workdir"))
    opts = EmuOptions(mcu={"uno": "atmega328p", "mega2560": "atmega2560"}[board], elf=elf,
                      seconds=0.3, uart_out=d / "uart.bin", **kw)
    run_emulator(opts, exe=emulator, timeout_s=EMU_TIMEOUT_S)
    msgs, _ = protocol.read_all((d / "uart.bin").read_bytes())
    config = [m for m in msgs if m.name == "CONFIG"][-1]
    flags = set()
    for m in msgs:
        if m.name == "STATUS":
            flags |= set(protocol.flag_names(m.flags))
    return config, flags


def test_settings_image_boots_the_board(emulator, board, firmware, tmp_path):
    """The image in the board's EEPROM at reset: the CONFIG frame shows its settings; a
    corrupted one gives the defaults and the EEPROM_DEFAULTS flag."""
    s = Settings(rate_hz=200, gyro_fs=3, accel_fs=0)
    image = settings_image.encode(s)
    elf = settings_image.elf_with_eeprom(firmware, image, tmp_path / "with.elf")
    config, flags = _boot(emulator, board, elf, workdir=tmp_path)
    assert (config.rate_hz, config.smplrt_div, config.gyro_fs, config.accel_fs) == (200, 4, 3, 0)
    assert "EEPROM_DEFAULTS" not in flags
    bad = bytearray(image)
    bad[10] ^= 0x40
    elf = settings_image.elf_with_eeprom(firmware, bytes(bad), tmp_path / "bad.elf")
    config, flags = _boot(emulator, board, elf, workdir=tmp_path)
    assert (config.rate_hz, config.gyro_fs, config.accel_fs) == (100, 1, 1)
    assert "EEPROM_DEFAULTS" in flags


def test_emulator_eeprom_option_boots_the_board(emulator, board, firmware, tmp_path):
    """The emulator's own `--eeprom FILE` (the raw EEPROM, docs/emulator.md) with the image
    at address 0; before the emulator had the option, the ELF's .eeprom section was the way."""
    from fixahrs.replay import eeprom_options, emulator_has_eeprom
    if not emulator_has_eeprom(Path(emulator)):
        return  # nothing to check yet: the replay then uses the ELF's section
    s = Settings(rate_hz=250, gyro_fs=2, accel_fs=3)
    mcu = "atmega328p" if board == "uno" else "atmega2560"
    ee = tmp_path / "eeprom.bin"
    ee.write_bytes(settings_image.eeprom_contents(s, mcu))
    opts = eeprom_options(ee, mcu=mcu, elf=firmware, seconds=0.3, uart_out=tmp_path / "u.bin")
    run_emulator(opts, exe=emulator, timeout_s=EMU_TIMEOUT_S)
    msgs, _ = protocol.read_all((tmp_path / "u.bin").read_bytes())
    config = [m for m in msgs if m.name == "CONFIG"][-1]
    assert (config.rate_hz, config.gyro_fs, config.accel_fs) == (250, 2, 3)


# --- the CSV reader -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def still_motion():
    t = np.arange(300) / 100.0
    return t, motion("tilted", t)[1]


HEADER_VARIANTS = {
    "canonical": HEADER_NED,
    "brackets": "Time (s),Gyroscope X (deg/s),Gyroscope Y (deg/s),Gyroscope Z (deg/s),"
                "Accelerometer X (g),Accelerometer Y (g),Accelerometer Z (g),"
                "Magnetometer X (uT),Magnetometer Y (uT),Magnetometer Z (uT)",
    "short": "timestamp,gx,gy,gz,ax,ay,az,mx,my,mz",
    "camel": "Time,GyroX,GyroY,GyroZ,AccX,AccY,AccZ,MagX_uT,MagY_uT,MagZ_uT",
    "spaced": "TIME [s], gyro-x ,gyro-y,gyro-z,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z",
}


@pytest.mark.host
def test_header_aliases_all_read_alike(tmp_path, still_motion):
    t, s = still_motion
    got = {}
    for name, header in HEADER_VARIANTS.items():
        p = write_file(tmp_path / f"{name}.csv", header, [t, s["gyro"], s["accel"], s["mag"]])
        got[name] = recording.load(p)
    ref = got["canonical"].rows
    for name, rec in got.items():
        assert np.array_equal(rec.rows, ref), name
        assert rec.columns["gyro_y_dps"] == [h.strip() for h in
                                             HEADER_VARIANTS[name].split(",")][2]
    # Explicit mapping, with columns in another order and unknown names.
    header = "stamp,foo,w1,w2,w3,f1,f2,f3,b1,b2,b3"
    p = write_file(tmp_path / "mapped.csv", header,
                   [t, np.zeros(len(t)), s["gyro"], s["accel"], s["mag"]])
    spec = ["t_s=stamp,gx=w1,gyro_y_dps=W2,gz=w3", "ax=f1,ay=f2,az=f3,mx=b1,my=b2,mz=b3"]
    rec = recording.load(p, columns=recording.parse_columns(spec))
    assert np.array_equal(rec.rows[:, :10], ref[:, :10])
    assert rec.truth_q is None and np.all(rec.rows[:, 10] == 25.0)


def _bad(tmp_path, t, s, edit=None, header=HEADER_NED, extra=()):
    p = write_file(tmp_path / "bad.csv", header, [t, s["gyro"], s["accel"], s["mag"], *extra])
    if edit is not None:
        lines = p.read_text().splitlines()
        edit(lines)
        p.write_text("\n".join(lines) + "\n")
    with pytest.raises(FatalError) as e:
        recording.load(p)
    return str(e.value)


def _cell(line_index, col, value):
    def edit(lines):
        cells = lines[line_index].split(",")
        cells[col] = value
        lines[line_index] = ",".join(cells)
    return edit


@pytest.mark.host
@pytest.mark.parametrize("case, edit, expected", [
    ("nan", _cell(11, 3, "nan"), ["line 12", "'gyro_z_dps'", "NaN"]),
    ("inf", _cell(7, 5, "-inf"), ["line 8", "'accel_y_g'", "infinite"]),
    ("text", _cell(5, 7, "1.2.3"), ["line 6", "'mag_x_ut'", "'1.2.3' is not a number"]),
    ("empty", _cell(9, 0, ""), ["line 10", "'t_s'", "empty"]),
    ("back", _cell(20, 0, "0.1"), ["line 21", "'t_s'", "goes back", "line 20"]),
    ("repeat", _cell(30, 0, "0.28"), ["line 31", "'t_s'", "repeats"]),
    ("short", lambda ls: ls.__setitem__(40, "0.39,1,2"), ["line 41", "3 cells"]),
])
def test_bad_cells_name_the_line_and_column(tmp_path, still_motion, case, edit, expected):
    t, s = still_motion
    msg = _bad(tmp_path, t, s, edit)
    for e in expected:
        assert e in msg, (case, msg)


@pytest.mark.host
@pytest.mark.parametrize("case, scale, expected", [
    ("accel m/s^2", {"accel": 9.80665}, ["accel_x_g", "m/s^2"]),
    ("accel mg", {"accel": 1000.0}, ["accel_x_g", "milli-g"]),
    ("mag gauss", {"mag": 0.01}, ["mag_x_ut", "gauss"]),
    ("mag nT", {"mag": 1000.0}, ["mag_x_ut", "nanotesla"]),
    ("time ms", {"t": 1000.0}, ["'t_s'", "milliseconds"]),
    ("time us", {"t": 1e6}, ["'t_s'", "microseconds"]),
    ("gyro rad/s", {"gyro": np.pi / 180}, ["gyro_x_dps", "rad/s"]),
    ("gyro mdps", {"gyro": 1e3}, ["gyro_x_dps", "millidegrees"]),
])
def test_wrong_units_are_seen_in_the_magnitudes(tmp_path, case, scale, expected):
    t = np.arange(500) / 100.0
    _, s = motion("aerobatic", t + 3.0)
    s = dict(s)
    t = t * scale.get("t", 1.0)
    for k in ("gyro", "accel", "mag"):
        s[k] = s[k] * scale.get(k, 1.0)
    msg = _bad(tmp_path, t, s)
    for e in expected:
        assert e in msg, (case, msg)


@pytest.mark.host
def test_other_file_problems(tmp_path, still_motion):
    t, s = still_motion
    msg = _bad(tmp_path, t, s, header=HEADER_NED.replace("mag_y_ut", "magnet_y"))
    assert "no column for mag_y_ut" in msg and "--columns" in msg
    msg = _bad(tmp_path, t, s, header=HEADER_NED.replace("gyro_x_dps", "Gyro X (rad/s)"))
    assert "'Gyro X (rad/s)'" in msg and "rad/s" in msg and "57.29578" in msg
    msg = _bad(tmp_path, t, s, header=HEADER_NED.replace("t_s", "time_ms"))
    assert "'time_ms'" in msg and "milliseconds" in msg
    msg = _bad(tmp_path, t, s, header=HEADER_NED + ",gx", extra=[s["gyro"][:, 0]])
    assert "'gyro_x_dps' and 'gx' both" in msg
    msg = _bad(tmp_path, t, s, header=HEADER_NED + ",q_w,q_x", extra=[np.ones(len(t)),
                                                                    np.zeros(len(t))])
    assert "q_y, q_z" in msg
    q = np.tile([1.0, 0.2, 0.0, 0.0], (len(t), 1))
    msg = _bad(tmp_path, t, s, header=HEADER_NED + ",q_w,q_x,q_y,q_z", extra=[q])
    assert "line 2" in msg and "norm" in msg
    # truth angles in radians
    t2 = np.arange(600) / 100.0
    tr, s2 = motion("aerobatic", t2 + 3.0)
    msg = _bad(tmp_path, t2, s2, header=HEADER_NED + ",yaw_deg,pitch_deg,roll_deg",
               extra=[np.radians(tr.ypr_deg)])
    assert "radians" in msg
    with pytest.raises(FatalError, match="at least two"):
        recording.load(write_file(tmp_path / "one.csv", HEADER_NED,
                                  [t[:1], s["gyro"][:1], s["accel"][:1], s["mag"][:1]]))
    with pytest.raises(FatalError, match="samples at 10 to 1000 Hz"):
        recording.load(write_file(tmp_path / "slow.csv", HEADER_NED,
                                  [t * 20, s["gyro"], s["accel"], s["mag"]]))


@pytest.mark.host
def test_a_bad_file_stops_the_cli_before_anything_runs(tmp_path, still_motion):
    t, s = still_motion
    p = write_file(tmp_path / "ms2.csv", HEADER_NED, [t, s["gyro"], s["accel"] * 9.81, s["mag"]])
    r = CliRunner().invoke(cli.app, ["sim", "--input", str(p), "--json",
                                     "--keep", str(tmp_path / "keep")])
    assert r.exit_code == 2
    assert "error:" in r.output and "m/s^2" in r.output
    assert not (tmp_path / "keep").exists()


@pytest.mark.host
def test_rate_and_range_choices():
    assert choose_rate(np.arange(100) * 0.01)[0] == 100
    assert choose_rate(np.arange(100) / 150.0)[0] == 125  # 150 Hz: 125 is nearer on a log scale
    assert choose_rate(np.arange(100) / 3000.0)[0] == 1000
    assert choose_rate(np.arange(100) / 33.0)[0] == 40
    lsb = counts.GYRO_LSB_PER_DPS
    assert smallest_range(np.array([250.1]), lsb) == 0  # 32763 counts: holds
    assert smallest_range(np.array([-250.09]), lsb) == 0  # -32761.8: holds
    assert smallest_range(np.array([-250.2]), lsb) == 1  # -32776: beyond -32768
    assert smallest_range(np.array([250.2]), lsb) == 1
    assert smallest_range(np.array([3000.0]), lsb) == 3


@pytest.mark.host
def test_capture_counts_come_back_exactly():
    rng = np.random.default_rng(4)
    n = 4000
    accel = rng.integers(-32768, 32768, (n, 3))
    gyro = rng.integers(-32768, 32768, (n, 3))
    accel[:3] = [[-32768, 32767, 0]] * 3
    gyro[:3] = [[32767, -32768, 1]] * 3
    temp = rng.integers(-5000, 20000, n)
    mag = rng.integers(-32760, 32761, (n, 3)) // 8  # below HOFL
    for fs in range(4):
        for asa in ((128, 128, 128), (176, 180, 166), (0, 255, 77)):
            rows = recording.counts_to_rows(np.arange(n) * 0.01, accel, gyro, mag, temp, fs,
                                            3 - fs, asa)
            back = counts.mpu_counts(rows, fs, 3 - fs)
            assert np.array_equal(back[:, 0:3], accel) and np.array_equal(back[:, 4:7], gyro)
            assert np.array_equal(back[:, 3], temp)
            h, _ = counts.ak_counts(rows[:, counts.COL_MAG], asa)
            assert np.array_equal(h, mag)



@pytest.mark.host
def test_reference_gets_the_counts_the_boards_filter_gets():
    """replay feeds the reference what app.cpp's fuse() gives the filter core: the field ASA
    adjusted in integers (rounded, as axes.h does), then remapped with saturating negations,
    here through the core's own functions (the twin). With raw * asa_adjustment instead, the
    up-to-half-count difference set the initial heading 0.15 deg apart (issue 5's done-when)."""
    from types import SimpleNamespace

    from fixahrs import twin
    from fixahrs.replay import _physical

    rng = np.random.default_rng(8)
    n = 3000
    gyro = rng.integers(-32768, 32768, (n, 3))
    accel = rng.integers(-32768, 32768, (n, 3))
    mag = rng.integers(-4000, 4001, (n, 3))
    gyro[:2], accel[:2], mag[:2] = [[-32768, 32767, -32768]] * 2, [[1, -32768, -1]] * 2, [[-1, 1, 3]] * 2
    raw = RawFrames(seq=np.arange(n), t_ns=np.arange(n) * 10_000_000, accel=accel, gyro=gyro,
                    mag=mag, temp=np.zeros(n, np.int64), mag_flags=np.ones(n, np.int64))
    for asa in ((176, 180, 166), (0, 255, 128)):
        for gfs, afs in ((1, 0), (3, 2)):
            cfg = SimpleNamespace(gyro_fs=gfs, accel_fs=afs, ak_cntl1=0x16, asa=asa)
            g, a, m, valid, _ = _physical(raw, np.arange(n), cfg, True)
            adj = np.stack([twin.asa_adjust(mag[:, k], asa[k]) for k in range(3)], axis=1)
            want_m = twin.chip_to_body(twin.ak8963_to_chip(adj))
            # exactly the board's integers, times the unit (not a value between two counts)
            assert np.array_equal(m, want_m * counts.AK8963_UT_PER_LSB[16])
            assert np.array_equal(g, twin.chip_to_body(gyro) / counts.GYRO_LSB_PER_DPS[gfs])
            assert np.array_equal(a, twin.chip_to_body(accel) / counts.ACCEL_LSB_PER_G[afs])
            assert valid.all()


# --- frames -------------------------------------------------------------------------------
# The test's own reading of frames.md's "Recordings" table, written out axis by axis.
NWU = np.diag([1.0, -1.0, -1.0])  # v_ned = NWU @ v_nwu (and back: it is its own inverse)
ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
SEQ = {"ned": "ZYX", "nwu": "ZYX", "enu": "ZXY"}
C = {"ned": np.eye(3), "nwu": NWU, "enu": ENU}


def in_convention(frame, v_ned):
    x, y, z = (np.asarray(v_ned)[..., i] for i in range(3))
    return {"ned": lambda: np.stack([x, y, z], -1), "nwu": lambda: np.stack([x, -y, -z], -1),
            "enu": lambda: np.stack([y, x, -z], -1)}[frame]()


def truth_in_convention(frame, q_ned):
    r = Rotation.from_quat(q_ned, scalar_first=True).as_matrix()
    c = C[frame]
    rf = Rotation.from_matrix(c.T @ r @ c)
    return rf.as_quat(scalar_first=True), rf.as_euler(SEQ[frame], degrees=True)


@pytest.mark.host
def test_conventions_mean_what_frames_md_says():
    def ypr(frame, yaw, pitch, roll):
        q = Rotation.from_euler("ZYX", [yaw, pitch, roll], degrees=True).as_quat(
            scalar_first=True)
        return truth_in_convention(frame, q[None])[1][0]
    for frame in ("nwu", "enu"):
        # level and at rest: specific force up, +1 g on z
        assert np.allclose(in_convention(frame, np.array([0.0, 0.0, -1.0])), [0, 0, 1])
        assert np.allclose(ypr(frame, 90, 0, 0), [-90, 0, 0])  # nose east: yaw -90
        assert np.allclose(ypr(frame, 0, 0, 20), [0, 0, 20])  # right wing down: roll +
    assert np.allclose(ypr("nwu", 0, 10, 0), [0, -10, 0])  # nose up: pitch - in nwu
    assert np.allclose(ypr("enu", 0, 10, 0), [0, 10, 0])  # ... + in enu
    assert np.allclose(ypr("enu", 30, 20, -15), [-30, 20, -15])
    assert np.allclose(ypr("nwu", 30, 20, -15), [-30, -20, -15])
    # nose north, level: the identity in every convention
    for frame in ("ned", "nwu", "enu"):
        assert np.allclose(ypr(frame, 0, 0, 0), 0)


def write_convention(path, frame, t, s, tr, truth="quat"):
    vec = {k: in_convention(frame, s[k]) for k in ("gyro", "accel", "mag")}
    q, e = truth_in_convention(frame, tr.q)
    header = HEADER_NED + ",temp_c"
    extra = []
    if truth == "quat":
        header += ",q_w,q_x,q_y,q_z"
        extra = [q]
    elif truth == "euler":
        header += ",yaw_deg,pitch_deg,roll_deg"
        extra = [e]
    return write_file(path, header, [t, vec["gyro"], vec["accel"], vec["mag"], s["temp"],
                                     *extra])


@pytest.mark.host
@pytest.mark.parametrize("truth", ["quat", "euler"])
def test_same_motion_in_each_convention_reads_the_same(tmp_path, truth):
    t = irregular_times(600)
    tr, s = motion("aerobatic", t + 2.0)
    recs = {f: recording.load(write_convention(tmp_path / f"{f}.csv", f, t, s, tr, truth), f)
            for f in ("ned", "nwu", "enu")}
    for f, rec in recs.items():
        assert np.array_equal(rec.rows, recs["ned"].rows), f  # bit for bit
        d = Rotation.from_quat(rec.truth_q, scalar_first=True).inv() * \
            Rotation.from_quat(tr.q, scalar_first=True)
        assert np.max(d.magnitude()) < 1e-9, f
    # and those rows are the chip's view of the motion (frames.md mounting)
    assert np.array_equal(recs["ned"].rows[:, 1:4], s["gyro"] * [1, -1, -1])


# --- on the emulated board ----------------------------------------------------------------


def test_csv_replay_gives_the_scenario_paths_counts(sim_run, board, tmp_path, emulator):
    """The rows the board sampled in a built-in scenario run, written to a CSV (body axes,
    NED) and replayed at their own times, give the same accel, gyro and temp counts."""
    run, an = sim_run(board=board, scenario="thesis", seconds=3.0)
    used = np.unique(an.raw_rows)
    used = used[used >= 0]
    rows = np.asarray(run.rows)[used]
    body = {"gyro": chip_to_body(rows[:, 1:4]), "accel": chip_to_body(rows[:, 4:7]),
            "mag": chip_to_body(rows[:, 7:10]), "temp": rows[:, 10]}
    p = write_ned(tmp_path / "scenario.csv", rows[:, 0], body)
    report, keep = replay(tmp_path, board, emulator, p, gyro_range_dps=500, accel_range_g=4)
    assert report["dropped"] == 0 and report["raw_mismatches"] == 0
    assert report["model_count_mismatches"] == 0
    scenario = {int(r): (tuple(an.raw.accel[i]), tuple(an.raw.gyro[i]), int(an.raw.temp[i]))
                for i, r in enumerate(an.raw_rows)}
    replayed = counts_by_row(keep)
    assert len(replayed) == len(used)
    for file_row, (accel, gyro, temp, _) in replayed.items():
        assert scenario[int(used[file_row])] == (accel, gyro, temp), file_row


def test_each_convention_replays_to_the_same_board_output(tmp_path, emulator):
    t = irregular_times(600)
    tr, s = motion("aerobatic", t + 2.0)
    outs = {}
    for frame in ("ned", "nwu", "enu"):
        p = write_convention(tmp_path / f"{frame}.csv", frame, t, s, tr, "euler")
        report, keep = replay(tmp_path, "uno", emulator, p, name=frame, frame=frame)
        assert report["dropped"] == 0 and report["raw_mismatches"] == 0
        outs[frame] = (counts_by_row(keep), report["ref_truth_rms_deg"])
    assert outs["nwu"][0] == outs["ned"][0] and outs["enu"][0] == outs["ned"][0]
    assert outs["ned"][1] is not None
    assert outs["nwu"][1] == pytest.approx(outs["ned"][1], rel=1e-9)
    assert outs["enu"][1] == pytest.approx(outs["ned"][1], rel=1e-9)


def test_rows_arrive_at_their_recorded_times(tmp_path, emulator, board):
    """Irregular intervals and gaps (below the firmware's 50 ms data-ready timeout) reach
    the board as recorded: its t_us steps are the file's steps. Also the CLI's JSON and CSV."""
    t = irregular_times(300, spread=0.4)
    for i, gap in ((60, 0.025), (150, 0.045), (220, 0.033)):
        t[i:] += gap
    tr, s = motion("thesis", t)
    p = write_ned(tmp_path / "irregular.csv", t, s, ",yaw_deg,pitch_deg,roll_deg",
                  [tr.ypr_deg])
    keep = tmp_path / f"cli-{board}"
    r = CliRunner().invoke(cli.app, ["sim", "--board", board, "--input", str(p), "--json",
                                     "--out", str(tmp_path / "o.csv"), "--keep", str(keep)])
    assert r.exit_code == 0, r.output
    report = json.loads(r.stdout)
    assert report["dropped"] == 0 and report["samples"] == len(t)
    assert report["timing_error_max_us"] < 20
    with open(tmp_path / "o.csv") as f:
        lines = list(csv.DictReader(f))
    assert list(lines[0])[:3] == ["t_s", "row", "t_us"] and "truth_yaw_deg" in lines[0]
    assert [int(x["row"]) for x in lines] == list(range(len(t)))
    board_us = np.array([int(x["t_us"]) for x in lines])
    file_us = t * 1e6
    err = np.diff(board_us) - np.diff(file_us)
    assert np.max(np.abs(err)) < 20, np.max(np.abs(err))
    assert lines[0]["ref_q_w"] != ""
    assert (lines[0]["q_w"] == "") == (report["attitude_samples"] == 0)
    for key in ("samples", "dropped", "saturated", "ref_rms_deg", "ref_max_deg", "rms_deg",
                "max_deg"):
        assert key in report


def test_saturation_is_counted(tmp_path, emulator):
    t = np.arange(200) / 100.0
    _, s = motion("static", t, errors=SensorErrors.ideal())
    s = dict(s)
    s["gyro"] = s["gyro"].copy()
    s["accel"] = s["accel"].copy()
    s["gyro"][50:80, 2] = 300.0  # beyond +-250 dps
    s["gyro"][90:95, 0] = -250.2  # -32776 LSB: beyond -32768
    s["accel"][120:130, 0] = 2.5  # beyond +-2 g
    p = write_ned(tmp_path / "sat.csv", t, s)
    report, keep = replay(tmp_path, "uno", emulator, p, gyro_range_dps=250, accel_range_g=2)
    assert report["saturated_gyro"] == 35 and report["saturated_accel"] == 10
    assert report["saturated"] == 45 and report["dropped"] == 0
    assert report["raw_mismatches"] == 0 and report["model_count_mismatches"] == 0
    got = counts_by_row(keep)
    assert got[60][1][2] == -32768  # chip z = -body z
    assert got[92][1][0] == -32768 and got[125][0][0] == 32767
    # Left to choose, the board takes ranges that hold the peaks: nothing saturates.
    report, _ = replay(tmp_path, "uno", emulator, p, name="auto")
    assert (report["gyro_range_dps"], report["accel_range_g"]) == (500, 4)
    assert report["saturated"] == 0


@pytest.mark.parametrize("via", ["eeprom", "elf", "uart"])
def test_settings_reach_the_board_each_way(tmp_path, emulator, via):
    """The EEPROM image in the ELF, and the fallback of `set` lines on the UART: the
    board's CONFIG shows the planned rate and ranges (analyse() stops otherwise). 125 Hz:
    RAW + ATTITUDE (72 bytes a sample) fit 115200 baud up to about 150 Hz."""
    t = np.arange(300) / 125.0
    _, s = motion("thesis", t, rate_hz=125.0)
    p = write_ned(tmp_path / "r125.csv", t, s)
    report, _ = replay(tmp_path, "uno", emulator, p, name=via, settings_via=via,
                       gyro_range_dps=1000, accel_range_g=8)
    assert report["settings_via"] == via and report["rate_hz"] == 125
    c = report["config"]
    assert (c["rate_hz"], c["smplrt_div"], c["gyro_fs"], c["accel_fs"]) == (125, 7, 2, 2)
    assert report["dropped"] == 0 and report["raw_mismatches"] == 0


def test_a_rate_the_board_cannot_follow_is_reported(tmp_path, emulator):
    t = np.arange(1000) / 1000.0
    _, s = motion("thesis", t, rate_hz=1000.0)
    p = write_ned(tmp_path / "fast.csv", t, s)
    report, _ = replay(tmp_path, "uno", emulator, p)
    assert report["rate_hz"] == 1000
    assert report["dropped"] > 0 and report["samples"] + report["dropped"] == 1000
    assert any("have no RAW frame" in n and "baud" in n for n in report["notes"])


def test_a_capture_replays_bit_for_bit(sim_run, board, tmp_path, emulator):
    """A sim run's UART capture is what `fixahrs log` writes: the bytes received. Replayed,
    the board sends the same RAW counts for every sample, field included (and, once the
    firmware streams them, the same ATTITUDE frames)."""
    run, an = sim_run(board=board, scenario="aerobatic", seconds=4.0)
    capture = tmp_path / f"{board}-aerobatic" / "uart.bin"
    report, _ = replay(tmp_path, board, emulator, capture, name="capture")
    assert report["kind"] == "capture" and report["lead_s"] == 0.0
    assert report["rows"] == an.report["samples"]
    assert report["dropped"] == 0 and report["raw_mismatches"] == 0
    assert report["capture_mismatches"] == 0, report["capture_mismatches_by_field"]
    # The board's timestamps: the same dt in every row, or nearly (one might be late by a
    # microsecond where the CPU was awake, or another interrupt running, at data-ready, not
    # in the same rows on every run; measured: none, or one sample 1 us late). Until the main loop's sleep check stopped calling a
    # function with a stack frame under cli, that held data-ready back by up to 9 us.
    assert report["capture_dt_mismatches"] <= 0.01 * report["rows"]
    assert report["capture_dt_max_diff_us"] <= 3
    if report["attitude_samples"]:
        # bit for bit for as long as the filter had the same inputs: every ATTITUDE frame of
        # the capture up to the first row whose dt differs (a timestamp a microsecond late
        # where the CPU happened to be awake at data-ready, in one run and not the other),
        # and more than half of them when no dt differs
        assert report["capture_attitude_mismatches"] == 0
        assert report["capture_attitude_compared"] >= report["capture_attitude_comparable"] - 2
        if report["capture_dt_mismatches"] == 0:
            assert report["capture_attitude_compared"] >= 0.5 * report["attitude_samples"]
    # Cut mid-stream: no CONFIG, so the ranges are given; the board starts from a lead.
    data = capture.read_bytes()
    cut = tmp_path / "cut.bin"
    cut.write_bytes(data[data.index(b"\x00", len(data) // 3) + 1:])
    with pytest.raises(FatalError, match="no CONFIG"):
        recording.load(cut)
    report, _ = replay(tmp_path, board, emulator, cut, name="cut", gyro_range_dps=500,
                       accel_range_g=4)
    assert report["lead_s"] > 0 and report["dropped"] == 0
    assert report["capture_mismatches"] == 0, report["capture_mismatches_by_field"]


def test_done_when_two_minutes_at_400_dps_on_both_boards(tmp_path, emulator):
    """Issue 5's done-when: 100 Hz, two minutes, irregular timestamps, rates up to 400 dps,
    both boards: nothing dropped, and the board within 0.02 deg RMS and 0.1 deg max of the
    reference. Until the firmware streams ATTITUDE frames, the raw and drop parts."""
    t = irregular_times(12000, spread=0.3, seed=5)
    tr, s = motion(FAST, t, seed=5)
    assert 350 < np.max(np.abs(s["gyro"])) < 400
    p = write_ned(tmp_path / "fast400.csv", t, s, ",q_w,q_x,q_y,q_z", [tr.q])
    for b in ("uno", "mega2560"):
        ensure_firmware(b)  # built before the runs share the machine
    with ThreadPoolExecutor(2) as pool:
        reports = list(pool.map(lambda b: replay(tmp_path, b, emulator, p)[0],
                                ("uno", "mega2560")))
    for r in reports:
        assert r["rows"] == 12000 and r["rate_hz"] == 100
        assert (r["gyro_range_dps"], r["accel_range_g"]) == (500, 2)
        assert r["dropped"] == 0 and r["samples"] == 12000 and r["board_dropped"] == 0
        assert r["raw_mismatches"] == 0 and r["model_count_mismatches"] == 0
        assert r["saturated"] == 0 and r["timing_error_max_us"] < 20
        # the reference on the board's samples follows the truth: frames and counts agree
        assert r["ref_truth_rms_deg"] < 5.0
        if r["attitude_samples"]:
            assert r["attitude_samples"] == 12000
            assert r["ref_rms_deg"] <= 0.02 and r["ref_max_deg"] <= 0.1, r["board"]
        else:
            assert r["ref_rms_deg"] is None and r["ref_max_deg"] is None
