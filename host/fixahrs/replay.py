"""`fixahrs sim --input FILE`: play a recording through the emulated board (issue 5).

plan() turns a Recording (recording.py) into the board's settings and the emulator's input;
simulate() gives the board its settings, runs the emulator with `--timing rows` (one
data-ready per row, at the row's time) and decodes its stream; analyse() matches every RAW
frame to the row it carries, counts what was dropped and saturated, runs the float64
reference (reference.py) on the same quantised samples the board used, and scores the
board's ATTITUDE frames against it and against the file's truth. run_replay() does it all.

The choices, each documented in docs/host.md ("Replay"):
- Rate: the firmware accepts 10..1000 Hz dividing 1000 (settings.cpp); the board is set to
  the one nearest the file's median interval (on a log scale) and told so in `notes`. Rows
  are still delivered one by one at their own times: a file faster than the board can keep
  up with shows up as `dropped`, it is never decimated.
- Ranges: the smallest that holds the file's peaks, unless given.
- Settings reach the board the way a real one gets them, from its EEPROM at boot
  (settings_image.py): the emulator's `--eeprom` when it has one, otherwise a copy of the
  ELF with an .eeprom section (which simavr loads), otherwise `set` lines on the UART.
- Lead: before the file's first row the board is held still at the first row's attitude
  (the first row with zero rate), at the board's rate, for LEAD_S: it boots, configures
  its sensors and starts its filter on the same samples the reference is given. These rows
  are not counted. A capture that begins at the board's boot is replayed on its own
  timeline instead, with no lead, so the replayed board starts exactly as the original did.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import math
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import counts, fxin, protocol, reference
from .boards import board as lookup_board
from .build import ensure_emulator, ensure_firmware
from .checks import ACCURACY_SETTLE_S, RawFrames, check_model_counts, check_raw
from .emulator import KIND_MPU, EmuOptions, read_model_log, read_uart, run_emulator
from .errors import FatalError
from .frames import ak_to_chip, angle_between_deg, ypr_deg_from_quat
from .recording import Recording, load
from .settings_image import (ACCEL_RANGES_G, GYRO_RANGES_DPS, RATES_HZ, Settings,
                             command_lines, eeprom_contents, elf_with_eeprom, encode,
                             range_code)
from .sim import _faults_seen, _last

LEAD_S = 0.3  # boot (H_RESET's 100 ms, the AK8963's set-up) and the filter's start
UART_LEAD_PER_COMMAND_S = 0.15  # each `set` reconfigures the sensors (another H_RESET)
TAIL_S = 0.03  # after the last row: its frames leave the UART (less than DRDY's 50 ms)
CLOCK_SEARCH_NS = (-1_000_000, 20_000_000)  # board clock behind emulated time: 0..20 ms
MATCH_TOLERANCE_NS = 100_000
SETTINGS_VIA = ("auto", "eeprom", "elf", "uart")
RAIL = (-32768, 32767)


@dataclass
class ReplayConfig:
    input: Path
    board: str = "uno"
    frame: str | None = None  # ned | nwu | enu (CSV only)
    gyro_range_dps: float | None = None
    accel_range_g: float | None = None
    columns: dict[str, str] = field(default_factory=dict)
    faults: tuple[str, ...] = ()
    settings_via: str = "auto"
    lead_s: float = LEAD_S
    timeout_s: float | None = None
    elf: Path | None = None
    emulator: Path | None = None


@dataclass
class ReplayPlan:
    recording: Recording
    settings: Settings
    file_rate_hz: float
    rows: np.ndarray  # the emulator's input: lead rows, then the file's rows (chip axes)
    n_lead: int  # rows before the file's first
    seconds: float  # emulated
    asa: tuple[int, int, int] | None
    notes: list[str] = field(default_factory=list)

    @property
    def rate_hz(self) -> int:
        return self.settings.rate_hz


def choose_rate(t_s: np.ndarray) -> tuple[int, float]:
    """(the accepted rate nearest the median interval on a log scale, the file's rate)."""
    med = float(np.median(np.diff(t_s)))
    return min(RATES_HZ, key=lambda r: abs(math.log(r * med))), 1.0 / med


def smallest_range(values: np.ndarray, lsb_per_unit: tuple[float, ...]) -> int:
    """The lowest range code whose counts hold every value without saturating (counts.py
    rounding); the largest range when none does."""
    v = np.asarray(values, dtype=float)
    for code, lsb in enumerate(lsb_per_unit):
        c = counts.round_half_away(v * lsb)
        if v.size == 0 or (c.max() <= RAIL[1] and c.min() >= RAIL[0]):
            return code
    return len(lsb_per_unit) - 1


@functools.lru_cache(maxsize=4)
def emulator_has_eeprom(exe: Path) -> bool:
    """Whether this fixahrs-emu takes `--eeprom FILE` (its usage text says)."""
    try:
        r = subprocess.run([str(exe), "--help"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return "--eeprom" in r.stdout + r.stderr


def settings_method(exe: Path, requested: str = "auto") -> str:
    if requested not in SETTINGS_VIA:
        raise FatalError(f"settings_via must be one of {', '.join(SETTINGS_VIA)}")
    if requested != "auto":
        return requested
    if emulator_has_eeprom(Path(exe)):
        return "eeprom"
    return "elf" if shutil.which("avr-objcopy") else "uart"


def plan(rec: Recording, cfg: ReplayConfig, via: str = "elf") -> ReplayPlan:
    notes = list(rec.notes)
    rate, file_rate = choose_rate(rec.t_s)
    if rec.kind == "capture" and rec.rate_hz in RATES_HZ:
        rate = rec.rate_hz
    elif abs(rate - file_rate) > 0.01 * file_rate:
        notes.append(f"the file's median interval is {1e3 / file_rate:.4g} ms "
                     f"({file_rate:.4g} Hz), not a rate the firmware accepts (10..1000 Hz "
                     f"dividing 1000): the board is set to {rate} Hz, and still gets every "
                     f"row at its recorded time")
    gyro = rec.rows[:, counts.COL_GYRO]
    accel = rec.rows[:, counts.COL_ACCEL]
    if cfg.gyro_range_dps is not None:
        gyro_fs = range_code(cfg.gyro_range_dps, GYRO_RANGES_DPS, "--gyro-range")
    elif rec.kind == "capture":
        gyro_fs = rec.gyro_fs
    else:
        gyro_fs = smallest_range(gyro, counts.GYRO_LSB_PER_DPS)
    if cfg.accel_range_g is not None:
        accel_fs = range_code(cfg.accel_range_g, ACCEL_RANGES_G, "--accel-range")
    elif rec.kind == "capture":
        accel_fs = rec.accel_fs
    else:
        accel_fs = smallest_range(accel, counts.ACCEL_LSB_PER_G)
    if rec.kind == "capture" and (gyro_fs, accel_fs) != (rec.gyro_fs, rec.accel_fs):
        notes.append("the board runs at other ranges than the capture's: its counts cannot "
                     "be the same")
    settings = Settings(rate_hz=rate, gyro_fs=gyro_fs, accel_fs=accel_fs)

    lead_s = cfg.lead_s
    if via == "uart":
        lead_s += UART_LEAD_PER_COMMAND_S * len(command_lines(settings))
    if rec.kind == "capture" and rec.from_boot:
        # The original timeline: the board's clock lags emulated time by a constant that
        # simulate_capture() measures and removes.
        rows = rec.rows.copy()
        rows[:, counts.COL_T] += rec.t0_s
        n_lead = 0
    else:
        n_lead = int(math.floor(lead_s * rate + 1e-9))
        lead = np.repeat(rec.rows[:1], n_lead, axis=0)
        lead[:, counts.COL_T] = lead_s - np.arange(n_lead, 0, -1) / rate
        lead[:, counts.COL_GYRO] = 0.0
        rows = np.vstack([lead, rec.rows])
        rows[n_lead:, counts.COL_T] += lead_s
    seconds = float(rows[-1, counts.COL_T]) + TAIL_S
    return ReplayPlan(rec, settings, file_rate, rows, n_lead, seconds, rec.asa, notes)


# --- running ------------------------------------------------------------------------------


@dataclass
class _EepromOptions(EmuOptions):
    """EmuOptions with `--eeprom`, until emulator.py has it."""

    eeprom: Path | None = None

    def argv(self, exe: Path) -> list[str]:
        args = super().argv(exe)
        return args + ["--eeprom", str(self.eeprom)] if self.eeprom is not None else args


def eeprom_options(eeprom: Path, **kw) -> EmuOptions:
    """EmuOptions(**kw) that also load the EEPROM from this file (`--eeprom`)."""
    if any(f.name == "eeprom" for f in dataclasses.fields(EmuOptions)):
        return EmuOptions(**kw, eeprom=eeprom)
    return _EepromOptions(**kw, eeprom=eeprom)


@dataclass
class ReplayRun:
    plan: ReplayPlan
    board: str
    via: str
    emu_result: object
    messages: list
    stream: protocol.StreamStats
    model_log: np.ndarray
    rows: np.ndarray  # as fed (the last pass)
    passes: int = 1


def _emu_options(p: ReplayPlan, via: str, mcu: str, elf: Path, workdir: Path,
                 faults) -> EmuOptions:
    kw = dict(mcu=mcu, elf=elf, seconds=p.seconds, input=workdir / "input.fxin",
              timing="rows", uart_out=workdir / "uart.bin", model_log=workdir / "model.log",
              faults=tuple(faults), asa=p.asa)
    if via == "elf":
        kw["elf"] = elf_with_eeprom(elf, encode(p.settings), workdir / "fixahrs-settings.elf")
    elif via == "eeprom":
        image = workdir / "eeprom.bin"
        image.write_bytes(eeprom_contents(p.settings, mcu))  # the emulator writes it back
        return eeprom_options(image, **kw)
    if via == "uart":
        lines = command_lines(p.settings)
        if lines:
            path = workdir / "uart_in.txt"
            path.write_text("".join(line + "\n" for line in lines))
            kw["uart_in"] = path
    return EmuOptions(**kw)


def _run_once(p: ReplayPlan, rows: np.ndarray, via: str, cfg: ReplayConfig,
              workdir: Path) -> ReplayRun:
    b = lookup_board(cfg.board)
    elf = Path(cfg.elf) if cfg.elf is not None else ensure_firmware(b.name)
    exe = Path(cfg.emulator) if cfg.emulator is not None else ensure_emulator()
    opts = _emu_options(p, via, b.mcu, elf, workdir, cfg.faults)
    fxin.write_input(opts.input, [rows])
    res = run_emulator(opts, exe=exe, timeout_s=cfg.timeout_s)
    msgs, stats = protocol.read_all(read_uart(opts.uart_out))
    return ReplayRun(p, b.name, via, res, msgs, stats, read_model_log(opts.model_log), rows)


def simulate(cfg: ReplayConfig, workdir: Path, rec: Recording | None = None) -> ReplayRun:
    lookup_board(cfg.board)
    if rec is None:  # read and checked before anything is built, run or written
        gyro_fs = None if cfg.gyro_range_dps is None else \
            range_code(cfg.gyro_range_dps, GYRO_RANGES_DPS, "--gyro-range")
        accel_fs = None if cfg.accel_range_g is None else \
            range_code(cfg.accel_range_g, ACCEL_RANGES_G, "--accel-range")
        rec = load(cfg.input, cfg.frame, cfg.columns, gyro_fs, accel_fs)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    exe = Path(cfg.emulator) if cfg.emulator is not None else ensure_emulator()
    via = settings_method(exe, cfg.settings_via)
    p = plan(rec, cfg, via)
    if via == "elf":
        p.notes.append("the emulator has no --eeprom: the settings image is loaded from an "
                       ".eeprom section in a copy of the firmware ELF")
    elif via == "uart":
        p.notes.append("settings sent as `set` lines on the UART (no EEPROM image could be "
                       "loaded); each reconfigures the sensors during the lead")
    if rec.kind == "capture":
        return _simulate_capture(p, via, cfg, workdir)
    return _run_once(p, p.rows, via, cfg, workdir)


# --- captures: the AK8963's phase ---------------------------------------------------------
# The emulated AK8963 measures every 10 ms on its own clock and keeps the row the MPU-9250
# took last (docs/emulator.md); which row a RAW frame's field comes from depends on where
# the measurements fall between rows. A first pass with a different field in every row
# (a code, below) shows which row each frame's field came from; the second pass puts the
# capture's field for that frame into that row, so the board reads the same counts.

_CODE_SPAN = 16000  # |HX| + |HY| + |HZ| stays below HOFL (4912 uT) at any ASA


def _code_counts(k: np.ndarray, bits: int) -> np.ndarray:
    span = _CODE_SPAN if bits == 16 else 4000
    k = np.asarray(k, dtype=np.int64)
    return np.stack([k % span - span // 2, (k // span) % span - span // 2,
                     np.full(len(k), span // 32)], axis=-1)


def _decode_counts(h: np.ndarray, bits: int) -> np.ndarray:
    span = _CODE_SPAN if bits == 16 else 4000
    h = np.asarray(h, dtype=np.int64)
    k = (h[:, 0] + span // 2) + span * (h[:, 1] + span // 2)
    return np.where(h[:, 2] == span // 32, k, -1)


def _mag_chip_for_counts(h: np.ndarray, asa, bits: int) -> np.ndarray:
    return ak_to_chip(np.asarray(h) * (counts.AK8963_UT_PER_LSB[bits] *
                                       counts.asa_adjustment(asa)))


def _simulate_capture(p: ReplayPlan, via: str, cfg: ReplayConfig, workdir: Path) -> ReplayRun:
    rec = p.recording
    rows = p.rows.copy()
    n_pass = 0
    for attempt in range(3):
        coded = rows.copy()
        coded[:, counts.COL_MAG] = _mag_chip_for_counts(
            _code_counts(np.arange(len(rows)), rec.mag_bits), rec.asa, rec.mag_bits)
        run = _run_once(p, coded, via, cfg, workdir)
        n_pass += 1
        m = match_frames(run)
        file_i, frame_i = m["file_row"], m["frame"]
        ok = file_i >= 0
        if not rec.from_boot or not ok.any():
            break
        # On the original timeline the replayed board's t_us should be the capture's.
        shift_us = float(np.median(m["raw"].t_ns[frame_i[ok]] // 1000
                                   - rec.raw["t_us"][file_i[ok]]))
        if abs(shift_us) <= 2.0 or attempt == 2:
            break
        rows[:, counts.COL_T] -= shift_us * 1e-6
        p.seconds = float(rows[-1, counts.COL_T]) + TAIL_S
    # Which row each replayed frame's field came from -> that row gets the capture's field.
    raw = m["raw"]
    target = np.full((len(rows), 3), np.nan)
    conflicts = 0
    absent = (raw.mag_flags & protocol.MAG_ABSENT) != 0
    src = _decode_counts(raw.mag, rec.mag_bits)
    want = rec.rows[:, counts.COL_MAG]
    for f, i in zip(frame_i[ok], file_i[ok]):
        k = src[f]
        if absent[f] or not 0 <= k < len(rows):
            continue
        if np.isnan(target[k, 0]):
            target[k] = want[i]
        elif not np.array_equal(target[k], want[i]):
            conflicts += 1
    have = ~np.isnan(target[:, 0])
    rows[have, counts.COL_MAG] = target[have]
    final = _run_once(p, rows, via, cfg, workdir)
    final.passes = n_pass + 1
    p.notes.append(f"capture: replayed in {n_pass + 1} passes (the first ones find which row "
                   f"each AK8963 measurement holds); {conflicts} frames wanted a field the "
                   f"emulated AK8963's timing could not give them")
    return final


# --- analysis -----------------------------------------------------------------------------


def clock_offset_ns(raw: RawFrames, mpu: np.ndarray) -> int:
    """How far the board's clock (RAW t_us) lags emulated time (model log t_ns).

    The lag is one constant (the firmware starts Timer1 after reset, the data-ready ISR adds
    a few cycles), but it can exceed a row interval, so nearest-in-time is not enough. Each
    candidate lag, taken from the pairs of frames and samples close in time, is scored by
    how many RAW frames then land on a model sample with the same accel, gyro and
    temperature counts; the best one wins."""
    if len(raw) == 0 or len(mpu) == 0:
        return 0
    mt = mpu["t_ns"].astype(np.int64)
    mv = mpu["v"].astype(np.int64)
    pick = np.unique(np.linspace(0, len(raw) - 1, min(len(raw), 400)).astype(int))
    bt = raw.t_ns[pick]
    lo = np.searchsorted(mt, bt + CLOCK_SEARCH_NS[0])
    hi = np.searchsorted(mt, bt + CLOCK_SEARCH_NS[1])
    cands = np.concatenate([mt[a:b] - t for a, b, t in zip(lo, hi, bt)])
    if not len(cands):
        return 0
    bins, n = np.unique(np.round(cands / 20_000).astype(np.int64), return_counts=True)
    best, best_score = 0, -1
    board = np.column_stack([raw.accel[pick], raw.temp[pick], raw.gyro[pick]])
    for b in bins[np.argsort(-n)][:24]:
        # refine within the bin: the median of the differences that fall in it
        d = cands[np.round(cands / 20_000).astype(np.int64) == b]
        off = int(np.median(d))
        j = np.clip(np.searchsorted(mt, bt + off), 1, len(mt) - 1)
        j = np.where(np.abs(mt[j - 1] - bt - off) < np.abs(mt[j] - bt - off), j - 1, j)
        near = np.abs(mt[j] - bt - off) <= MATCH_TOLERANCE_NS
        same = np.all(mv[j][:, :7] == board, axis=1) & near
        score = int(same.sum())
        if score > best_score:
            best, best_score = off, score
    return best


def match_frames(run: ReplayRun) -> dict:
    """RAW frames -> model samples -> input rows -> file rows."""
    raw = RawFrames.from_messages(run.messages)
    log = run.model_log
    mpu = log[log["kind"] == KIND_MPU]
    off = clock_offset_ns(raw, mpu)
    shifted = dataclasses.replace(raw, t_ns=raw.t_ns + off)
    rc = check_raw(shifted, log, run.plan.rate_hz)
    model_row = np.where(rc.model_index >= 0,
                         mpu["row"].astype(np.int64)[np.maximum(rc.model_index, 0)]
                         if len(mpu) else -1, -1)
    file_row_of_frame = np.where(model_row >= run.plan.n_lead, model_row - run.plan.n_lead, -1)
    n = len(run.plan.recording)
    file_row_of_frame[file_row_of_frame >= n] = -1
    # one frame per file row (a row can only give one sample)
    frames = np.flatnonzero(file_row_of_frame >= 0)
    return {"raw": raw, "offset_ns": off, "check": rc, "mpu": mpu,
            "frame": frames, "file_row": file_row_of_frame[frames],
            "frame_file_row": file_row_of_frame}


def _neg_sat(v: np.ndarray) -> np.ndarray:
    """axes.h's saturating negation of int16 counts: -(-32768) is 32767."""
    return np.where(v == RAIL[0], RAIL[1], -v)


def _board_body_counts(chip: np.ndarray) -> np.ndarray:
    """firmware/core/axes.h chip_to_body on counts: (x, -y, -z), negations saturating."""
    chip = np.asarray(chip, dtype=np.int64)
    return np.stack([chip[:, 0], _neg_sat(chip[:, 1]), _neg_sat(chip[:, 2])], axis=-1)


def _physical(raw: RawFrames, idx: np.ndarray, cfgmsg, mode_9dof: bool):
    """Body-axis samples of RAW frames idx: exactly the counts the board's filter gets
    (app.cpp fuse(): ASA adjusted in integers, remapped by axes.h; the calibration is the
    identity, as replay's settings image leaves it), in physical units.

    The field must be the board's *rounded* ASA-adjusted counts, not raw * asa_adjustment:
    the rounding moves each axis by up to half a count (0.075 uT), which tilts the initial
    heading by up to ~0.15 deg and, the filter converging slowly in heading, shows as the
    largest board-vs-reference differences of a replay."""
    gyro_fs, accel_fs = cfgmsg.gyro_fs, cfgmsg.accel_fs
    bits = 16 if (cfgmsg.ak_cntl1 & 0x10 or not cfgmsg.ak_cntl1) else 14
    gyro = _board_body_counts(raw.gyro[idx]) / counts.GYRO_LSB_PER_DPS[gyro_fs]
    accel = _board_body_counts(raw.accel[idx]) / counts.ACCEL_LSB_PER_G[accel_fs]
    h = counts.asa_adjust_counts(raw.mag[idx], np.asarray(cfgmsg.asa, dtype=np.int64))
    ak = np.asarray(h, dtype=np.int64)
    chip = np.stack([ak[:, 1], ak[:, 0], _neg_sat(ak[:, 2])], axis=-1)  # ak8963_to_chip
    mag = _board_body_counts(chip) * counts.AK8963_UT_PER_LSB[bits]
    flags = raw.mag_flags[idx]
    valid = ((flags & (protocol.MAG_HOFL | protocol.MAG_ABSENT)) == 0) & np.any(raw.mag[idx], 1)
    sat = np.any((raw.accel[idx] <= RAIL[0]) | (raw.accel[idx] >= RAIL[1]), axis=1)
    return gyro, accel, (mag if mode_9dof else None), valid, sat


def reference_settings(s: Settings) -> reference.MadgwickSettings:
    """The reference filter with the board's gains, as its fixed-point core holds them
    (beta Q0.16 rad/s, zeta Q0.24 rad/s^2)."""
    return reference.MadgwickSettings(beta=s.beta_q16 / 65536.0, zeta=s.zeta_q24 / float(1 << 24),
                                      declination_deg=s.decl_cdeg / 100.0)


def _rms_max(err_deg: np.ndarray):
    err_deg = np.asarray(err_deg, dtype=float)
    if not len(err_deg):
        return None, None
    return float(np.sqrt(np.mean(err_deg ** 2))), float(np.max(err_deg))


def analyse(run: ReplayRun) -> tuple[dict, dict]:
    """The report, and per-file-row arrays for write_csv()."""
    p, rec, msgs = run.plan, run.plan.recording, run.messages
    m = match_frames(run)
    raw, frames, file_rows = m["raw"], m["frame"], m["file_row"]
    n_rows = len(rec)
    carried = np.unique(file_rows)
    status = _last(msgs, "STATUS")
    # The configuration the board runs the file with: the last CONFIG before its first row.
    first_msg = None
    if len(frames):
        raws = [i for i, x in enumerate(msgs) if x.name == "RAW"]
        first_msg = raws[frames[0]]
    configs = [(i, x) for i, x in enumerate(msgs) if x.name == "CONFIG"
               and (first_msg is None or i < first_msg)]
    if not configs:
        raise FatalError("the board sent no CONFIG frame before the recording's first row; "
                         "it did not configure its sensors (see the run's texts)")
    cfg_at, cfgmsg = configs[-1]
    want = p.settings
    got = (cfgmsg.rate_hz, cfgmsg.gyro_fs, cfgmsg.accel_fs)
    if got != (want.rate_hz, want.gyro_fs, want.accel_fs):
        raise FatalError(f"the board runs at {got[0]} Hz, gyro code {got[1]}, accel code "
                         f"{got[2]}, not the {want.rate_hz} Hz, {want.gyro_fs}, "
                         f"{want.accel_fs} planned: the settings did not reach it "
                         f"(via {run.via})")

    # Timing: the board's data-ready time of each row against the row's own time.
    row_t_ns = np.round(run.rows[p.n_lead + file_rows, counts.COL_T] * 1e9).astype(np.int64)
    t_err_us = (raw.t_ns[frames] + m["offset_ns"] - row_t_ns) / 1000.0
    sat_g = np.any((raw.gyro[frames] <= RAIL[0]) | (raw.gyro[frames] >= RAIL[1]), axis=1)
    sat_a = np.any((raw.accel[frames] <= RAIL[0]) | (raw.accel[frames] >= RAIL[1]), axis=1)
    log = run.model_log
    first_t = int(m["mpu"]["t_ns"][m["check"].model_index[frames[0]]]) if len(frames) else 0
    mc, mc_lsb = check_model_counts(log, run.rows, cfgmsg.gyro_fs, cfgmsg.accel_fs,
                                    from_t_ns=first_t)

    # The reference on every RAW frame since that CONFIG (the lead included: the board's
    # filter starts on them too), dt from the board's own t_us as the firmware takes it.
    raw_msg_index = [i for i, x in enumerate(msgs) if x.name == "RAW"]
    ref_frames = np.array([k for k, i in enumerate(raw_msg_index) if i > cfg_at], dtype=int)
    per: dict[str, np.ndarray] = {"file_row": file_rows, "t_us": raw.t_ns[frames] // 1000}
    per["t_s"] = rec.t_s[file_rows] + rec.t0_s
    ref_q = np.full((len(frames), 4), np.nan)
    if len(ref_frames):
        gyro, accel, mag, valid, sat = _physical(raw, ref_frames, cfgmsg, bool(want.mode_9dof))
        rs = reference_settings(want)
        out = reference.run(raw.t_ns[ref_frames] * 1e-9, gyro, accel, mag, valid, rs, sat)
        pos = {int(f): k for k, f in enumerate(ref_frames)}
        for n, f in enumerate(frames):
            if int(f) in pos:
                ref_q[n] = out.q[pos[int(f)]]
    per["ref_q"] = ref_q

    # The board's attitude: ATTITUDE frames carry the t_us of the sample they follow.
    att = [x for x in msgs if x.name == "ATTITUDE"]
    board_q = np.full((len(frames), 4), np.nan)
    if att:
        by_t = {}
        for x in att:
            by_t[x.t_us] = x
        for n, f in enumerate(frames):
            x = by_t.get(int(raw.t_ns[f] // 1000) % (1 << 32))
            if x is not None:
                board_q[n] = protocol.quat_from_q30(x.q_q30)
    have_att = ~np.isnan(board_q[:, 0])
    board_q[have_att] /= np.linalg.norm(board_q[have_att], axis=1, keepdims=True)
    per["q"] = board_q

    report = {
        "board": run.board,
        "input": str(rec.path),
        "kind": rec.kind,
        "frame": rec.frame,
        "columns": rec.columns or None,
        "rows": n_rows,
        "file_rate_hz": round(p.file_rate_hz, 6),
        "rate_hz": want.rate_hz,
        "gyro_range_dps": want.gyro_range_dps,
        "accel_range_g": want.accel_range_g,
        "settings_via": run.via,
        "lead_s": float(run.rows[p.n_lead, counts.COL_T]) if p.n_lead else 0.0,
        "emulated_s": run.emu_result.emulated_s,
        "wall_s": run.emu_result.wall_s,
        "samples": int(len(carried)),
        "dropped": int(n_rows - len(carried)),
        "board_dropped": None if status is None else status.dropped,
        "saturated": int(np.count_nonzero(sat_g | sat_a)),
        "saturated_gyro": int(np.count_nonzero(sat_g)),
        "saturated_accel": int(np.count_nonzero(sat_a)),
        "clock_offset_us": m["offset_ns"] / 1000.0,
        "timing_error_max_us": float(np.max(np.abs(t_err_us))) if len(t_err_us) else None,
        "raw_mismatches": m["check"].mismatches,
        "mismatch_examples": m["check"].examples,
        "model_count_mismatches": mc,
        "model_count_max_lsb": mc_lsb,
        "attitude_samples": int(np.count_nonzero(have_att)),
        "ref_rms_deg": None, "ref_max_deg": None,
        "rms_deg": None, "max_deg": None,
        "ref_truth_rms_deg": None, "ref_truth_max_deg": None,
        "settle_s": ACCURACY_SETTLE_S,
        "crc_errors": run.stream.crc_errors,
        "stream": run.stream.as_dict(),
        "status": None if status is None else protocol.flag_names(status.flags),
        "faults": _faults_seen(msgs),
        "texts": [x.text for x in msgs if x.name == "TEXT"],
        "config": dict(cfgmsg.values),
        "notes": p.notes,
    }
    if report["dropped"]:
        report["notes"] = p.notes + [_drop_note(report, want)]
    if have_att.any():
        ok = have_att & ~np.isnan(ref_q[:, 0])
        if ok.any():
            report["ref_rms_deg"], report["ref_max_deg"] = _rms_max(
                angle_between_deg(ref_q[ok], board_q[ok]))
    if rec.truth_q is not None:
        truth = rec.truth_q[file_rows]
        per["truth_q"] = truth
        settled = rec.t_s[file_rows] >= ACCURACY_SETTLE_S
        ok = settled & ~np.isnan(ref_q[:, 0])
        if ok.any():
            report["ref_truth_rms_deg"], report["ref_truth_max_deg"] = _rms_max(
                angle_between_deg(truth[ok], ref_q[ok]))
        ok = settled & have_att
        if ok.any():
            report["rms_deg"], report["max_deg"] = _rms_max(
                angle_between_deg(truth[ok], board_q[ok]))
    if rec.kind == "capture":
        report.update(_compare_capture(rec, raw, frames, file_rows, att))
    return report, per


def _drop_note(report: dict, s: Settings) -> str:
    """Why rows went missing, in the board's own terms."""
    rate = report["file_rate_hz"]
    frame_bytes = len(protocol.to_wire(protocol.make("RAW"))) * s.raw_on
    if report["attitude_samples"]:
        frame_bytes += len(protocol.to_wire(protocol.make("ATTITUDE")))
    need, have = rate * frame_bytes, s.baud / 10.0  # 8N1: ten bit times a byte
    why = (f"; at {rate:.4g} rows/s its frames need {need:.0f} bytes/s, the UART at {s.baud} "
           f"baud carries {have:.0f}" if need > have else "")
    return (f"{report['dropped']} of {report['rows']} rows have no RAW frame: the board "
            f"missed {report['board_dropped']} data-ready interrupts and could not send "
            f"{report['stream']['seq_gaps']} frames it numbered{why}")


UNSETTLED = reference.FLAG_INITIALISING | reference.FLAG_HEADING_UNALIGNED  # ATTITUDE flags


def _compare_capture(rec: Recording, raw: RawFrames, frames, file_rows, att) -> dict:
    """The replayed board's RAW (and ATTITUDE) frames against the capture's, row by row."""
    c = rec.raw
    fields = {"accel": (raw.accel, c["accel"]), "gyro": (raw.gyro, c["gyro"]),
              "mag": (raw.mag, c["mag"])}
    bad = np.zeros(len(frames), dtype=bool)
    by_field = {}
    for name, (mine, theirs) in fields.items():
        d = np.any(mine[frames] != theirs[file_rows], axis=1)
        by_field[name] = int(d.sum())
        bad |= d
    d = raw.temp[frames] != c["temp"][file_rows]
    by_field["temp"] = int(d.sum())
    bad |= d
    out = {"capture_frames": int(len(rec)), "capture_mismatches": int(bad.sum()),
           "capture_mismatches_by_field": by_field, "capture_attitude_mismatches": None,
           "capture_attitude_compared": 0, "capture_attitude_comparable": 0}
    # The board's dt (from its data-ready timestamps) against the capture's, row by row: an
    # interrupt that happens to be busy when data-ready fires delays the timestamp by a
    # microsecond or two, and not in the same samples on every run.
    # Only the dt of samples the filter integrates count: those after the capture's filter
    # had its orientation (ATTITUDE flags without INITIALISING or HEADING_UNALIGNED).
    t_mine = (raw.t_ns[frames] // 1000).astype(np.int64)
    t_theirs = rec.raw["t_us"][file_rows].astype(np.int64)
    start = 0
    if len(rec.attitude.get("t_us", ())):
        settled = rec.attitude["t_us"][(rec.attitude["flags"] & UNSETTLED) == 0]
        if len(settled):
            start = int(np.searchsorted(t_theirs, settled[0]))
    dt_bad = np.flatnonzero(np.diff(t_mine) != np.diff(t_theirs)) + 1
    dt_bad = dt_bad[dt_bad > start]
    out["capture_dt_mismatches"] = int(dt_bad.size)
    out["capture_dt_max_diff_us"] = int(np.abs(np.diff(t_mine) - np.diff(t_theirs))[
        start:].max(initial=0))
    if att and len(rec.attitude["t_us"]):
        # the capture's ATTITUDE per row (same t_us as its RAW frame) vs the replay's, while
        # the filter has had the same inputs: up to the first row whose dt differs
        theirs = {int(t): q for t, q in zip(rec.attitude["t_us"], rec.attitude["q_q30"])}
        mine = {x.t_us: x.q_q30 for x in att}
        upto = int(dt_bad[0]) if dt_bad.size else len(frames)
        diff = compared = comparable = 0
        for f, i in zip(frames[:upto], file_rows[:upto]):
            a = mine.get(int(raw.t_ns[f] // 1000) % (1 << 32))
            b = theirs.get(int(rec.raw["t_us"][i]))
            comparable += b is not None
            if a is not None and b is not None:
                compared += 1
                diff += tuple(a) != tuple(b)
        out["capture_attitude_mismatches"] = diff
        out["capture_attitude_compared"] = compared
        out["capture_attitude_comparable"] = comparable
    return out


# --- output -------------------------------------------------------------------------------

def csv_columns(with_truth: bool) -> list[str]:
    cols = ["t_s", "row", "t_us"]
    for prefix in ("", "ref_") + (("truth_",) if with_truth else ()):
        cols += [f"{prefix}yaw_deg", f"{prefix}pitch_deg", f"{prefix}roll_deg",
                 f"{prefix}q_w", f"{prefix}q_x", f"{prefix}q_y", f"{prefix}q_z"]
    return cols


def write_csv(per: dict, path: Path) -> int:
    """One line per file row the board streamed: the file's time and row, the board's t_us,
    then the board's attitude (empty without ATTITUDE frames), the reference's and the
    truth's (when the file has one), each as yaw / pitch / roll (deg) and q; NED, ZYX."""
    with_truth = "truth_q" in per
    n = len(per["file_row"])
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(csv_columns(with_truth))
        keys = ["q", "ref_q"] + (["truth_q"] if with_truth else [])
        angles = {}
        for k in keys:
            q = per[k]
            ok = ~np.isnan(q[:, 0])
            a = np.full((n, 3), np.nan)
            if ok.any():
                a[ok] = ypr_deg_from_quat(q[ok])
            angles[k] = a
        for i in range(n):
            out = [f"{per['t_s'][i]:.6f}", int(per["file_row"][i]), int(per["t_us"][i])]
            for k in keys:
                q = per[k][i]
                if np.isnan(q[0]):
                    out += [""] * 7
                else:
                    out += [f"{a:.4f}" for a in angles[k][i]] + [f"{c:.7f}" for c in q]
            w.writerow(out)
    return n


def run_replay(cfg: ReplayConfig, out_csv: Path | None = None,
               keep_dir: Path | None = None) -> dict:
    start = time.monotonic()
    if keep_dir is not None:
        report = _run_in(cfg, Path(keep_dir), out_csv)
    else:
        with tempfile.TemporaryDirectory(prefix="fixahrs-replay-") as d:
            report = _run_in(cfg, Path(d), out_csv)
    report["host_wall_s"] = round(time.monotonic() - start, 3)
    return report


def _run_in(cfg: ReplayConfig, workdir: Path, out_csv: Path | None) -> dict:
    run = simulate(cfg, workdir)
    report, per = analyse(run)
    if out_csv is not None:
        try:
            write_csv(per, Path(out_csv))
        except OSError as e:
            raise FatalError(f"cannot write {out_csv}: {e.strerror}") from None
    return report
