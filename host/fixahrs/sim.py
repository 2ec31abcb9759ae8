"""`fixahrs sim`: drive the emulated board through a scenario and judge what it sent.

simulate() builds what is needed, writes (or streams) the sensor rows, runs the emulator
and decodes its UART capture; analyse() compares the board's RAW frames bit for bit with
the model log, counts dropped samples, collects STATUS/TEXT, and scores ATTITUDE frames
against the truth; write_csv() saves the per-sample log. run_sim() does all three.

Report keys (one JSON object with `fixahrs sim --json`): see docs/host.md.
"""

from __future__ import annotations

import csv
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import fxin, protocol
from .boards import board as lookup_board
from .build import ensure_emulator, ensure_firmware
from .checks import (ACCURACY_SETTLE_S, RawFrames, attitude_errors_deg, check_model_counts,
                     check_raw, count_unsent, match_nearest, summarize_errors, unwrap_u32)
from .emulator import (KIND_AK, KIND_MPU, ROW_NONE, EmuOptions, EmuResult, read_model_log,
                       read_uart, run_emulator)
from .errors import FatalError
from .frames import wrap_deg, ypr_deg_from_quat
from .sensors import OUTPUT_RATE_HZ, ROW_RATE_HZ, SensorErrors, sensor_rows
from .trajectory import MagField, scenario as lookup_scenario, truth_at

DEFAULT_RATE_HZ = 100  # when no CONFIG frame says otherwise


@dataclass
class SimConfig:
    board: str = "uno"
    scenario: str = "static"
    seconds: float = 10.0
    seed: int = 0
    faults: tuple[str, ...] = ()
    ideal: bool = False  # sensors without errors (fidelity tests)
    errors: SensorErrors | None = None  # overrides `ideal`
    mag_field: MagField = field(default_factory=MagField)
    row_rate_hz: float = ROW_RATE_HZ
    output_rate_hz: float = OUTPUT_RATE_HZ  # sizes the sensor noise (sensors.py)
    margin_s: float = 1.0  # rows generated past `seconds`
    stream: bool = False  # pipe the rows into the emulator instead of writing a file
    timing: str = "odr"
    realtime: bool = False
    ad0: int | None = None
    asa: tuple[int, int, int] | None = None
    mpu_clock_ppm: int = 0  # the MPU-9250's sample clock against nominal (--mpu-clock)
    uart_in: Path | None = None
    timeout_s: float | None = None
    elf: Path | None = None  # use this firmware instead of building build/<board>/fixahrs.elf
    emulator: Path | None = None  # use this binary instead of building build/emu/fixahrs-emu

    def sensor_errors(self) -> SensorErrors:
        if self.errors is not None:
            return self.errors
        return SensorErrors.ideal() if self.ideal else SensorErrors()


@dataclass
class SimRun:
    """Everything one emulation left behind, decoded."""

    config: SimConfig
    emu: EmuResult
    messages: list[protocol.Message]
    stream: protocol.StreamStats
    model_log: np.ndarray
    rows: np.ndarray | None  # the input rows (memory-mapped), None when streamed
    host_wall_s: float


def simulate(cfg: SimConfig, workdir: Path) -> SimRun:
    """Build, generate the input, run the emulator in workdir, decode the capture."""
    start = time.monotonic()
    b = lookup_board(cfg.board)
    lookup_scenario(cfg.scenario)  # fail before building for a bad name
    if cfg.seconds <= 0:
        raise FatalError("--seconds must be positive")
    elf = Path(cfg.elf) if cfg.elf is not None else ensure_firmware(b.name)
    exe = Path(cfg.emulator) if cfg.emulator is not None else ensure_emulator()
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    rows = sensor_rows(cfg.scenario, cfg.seconds + cfg.margin_s, cfg.sensor_errors(),
                       cfg.seed, cfg.row_rate_hz, cfg.mag_field,
                       output_rate_hz=cfg.output_rate_hz)
    opts = EmuOptions(mcu=b.mcu, elf=elf, seconds=cfg.seconds, timing=cfg.timing,
                      uart_out=workdir / "uart.bin", uart_in=cfg.uart_in,
                      model_log=workdir / "model.log", faults=tuple(cfg.faults),
                      realtime=cfg.realtime, ad0=cfg.ad0, asa=cfg.asa,
                      mpu_clock_ppm=cfg.mpu_clock_ppm)
    input_rows = None
    if cfg.stream:
        emu = run_emulator(opts, rows=rows, exe=exe, timeout_s=cfg.timeout_s)
    else:
        path = workdir / "input.fxin"
        fxin.write_input(path, rows)
        opts.input = path
        emu = run_emulator(opts, exe=exe, timeout_s=cfg.timeout_s)
        input_rows = fxin.map_input(path)
    messages, stats = protocol.read_all(read_uart(opts.uart_out))
    return SimRun(cfg, emu, messages, stats, read_model_log(opts.model_log), input_rows,
                  time.monotonic() - start)


@dataclass
class Analysis:
    report: dict
    raw: RawFrames
    raw_rows: np.ndarray  # input row of each RAW frame (model's, or from its time)
    attitude: dict[str, np.ndarray] = field(default_factory=dict)  # per ATTITUDE frame


def _last(messages, name):
    found = [m for m in messages if m.name == name]
    return found[-1] if found else None


def _faults_seen(messages) -> list[str]:
    """Fault names from STATUS.fault, and any fault name a TEXT message mentions."""
    seen: list[str] = []
    for m in messages:
        names = []
        if m.name == "STATUS" and m.fault:
            names = [protocol.fault_name(m.fault)]
        elif m.name == "TEXT":
            words = set(m.text.replace(":", " ").replace(",", " ").split())
            names = [f for f in protocol.FAULTS[1:] if f in words]
        seen += [n for n in names if n not in seen]
    return seen


def _input_rows(model_index: np.ndarray, t_ns: np.ndarray, mpu: np.ndarray,
                row_rate_hz: float) -> np.ndarray:
    """The input row behind each frame: the model sample's row where the frame matched one,
    else the row in force at the frame's own time (zero-order hold)."""
    held = np.floor(np.asarray(t_ns) * 1e-9 * row_rate_hz).astype(np.int64)
    if len(mpu) == 0:
        return held
    model_rows = mpu["row"].astype(np.int64)[np.maximum(model_index, 0)]
    return np.where((model_index >= 0) & (model_rows != ROW_NONE), model_rows, held)


def analyse(run: SimRun) -> Analysis:
    cfg, msgs, log = run.config, run.messages, run.model_log
    config = _last(msgs, "CONFIG")
    status = _last(msgs, "STATUS")
    rate_hz = float(config.rate_hz) if config is not None and config.rate_hz else DEFAULT_RATE_HZ
    raw = RawFrames.from_messages(msgs)
    rc = check_raw(raw, log, rate_hz)
    mpu = log[log["kind"] == KIND_MPU]
    grace_ns = max(2.0 / rate_hz, 0.05) * 1e9
    dropped = count_unsent(log, rc.model_index, run.emu.emulated_s * 1e9, grace_ns)
    raw_rows = _input_rows(rc.model_index, raw.t_ns, mpu, cfg.row_rate_hz)

    model_count_mismatches = model_count_max_lsb = None
    if run.rows is not None and config is not None:
        matched = rc.model_index[rc.model_index >= 0]
        first_t_ns = int(mpu["t_ns"][matched.min()]) if len(matched) else 0
        model_count_mismatches, model_count_max_lsb = check_model_counts(
            log, run.rows, config.gyro_fs, config.accel_fs, from_t_ns=first_t_ns)

    report = {
        "board": cfg.board,
        "scenario": cfg.scenario,
        "seed": cfg.seed,
        "ideal": cfg.errors is None and cfg.ideal,
        "emulated_s": run.emu.emulated_s,
        "wall_s": run.emu.wall_s,
        "host_wall_s": round(run.host_wall_s, 3),
        "emulated_mhz": run.emu.emulated_mhz,
        "rate_hz": rate_hz,
        "samples": len(raw),
        "expected_samples": int(round(cfg.seconds * rate_hz)),
        "dropped": dropped,
        "board_dropped": None if status is None else status.dropped,
        "raw_matched": rc.matched,
        "raw_unmatched": rc.unmatched,
        "raw_mismatches": rc.mismatches,
        "mag_checked": rc.mag_checked,
        "mismatch_examples": rc.examples,
        "model_mpu_samples": int(len(mpu)),
        "model_mag_samples": int(np.sum(log["kind"] == KIND_AK)),
        "model_count_mismatches": model_count_mismatches,
        "model_count_max_lsb": model_count_max_lsb,
        "crc_errors": run.stream.crc_errors,
        "stream": run.stream.as_dict(),
        "status": None if status is None else protocol.flag_names(status.flags),
        "fault": None if status is None else protocol.fault_name(status.fault),
        "faults": _faults_seen(msgs),
        "faults_injected": run.emu.faults,
        "texts": [m.text for m in msgs if m.name == "TEXT"],
        "config": None if config is None else dict(config.values),
        "attitude_samples": 0,
        "settle_s": ACCURACY_SETTLE_S,
        "rms_deg": None,
        "max_deg": None,
        "ypr_vs_quat_max_deg": None,
        "ref_samples": 0,
        "ref_rms_deg": None,
        "ref_max_deg": None,
    }
    analysis = Analysis(report, raw, raw_rows)
    _score_attitude(run, analysis, mpu, rate_hz)
    _score_reference(run, analysis)
    return analysis


def reference_of_stream(messages, settings=None) -> dict | None:
    """The float64 reference on the board's own RAW frames, and the board's ATTITUDE for
    each: RAW frames since the last CONFIG before the first RAW one (the board's filter
    starts there), converted as the board converts them (replay._physical: ASA, AK8963 ->
    chip -> body, counts at the CONFIG's ranges, dt from t_us, the field invalid when HOFL
    or absent), the reference with the board's gains (replay.reference_settings; default
    Settings when not given). Returns None without RAW and CONFIG frames, else arrays
    `t_us`, `ref_q`, `board_q` (NaN rows where no ATTITUDE frame carries that t_us)."""
    from . import reference
    from .replay import _physical, reference_settings
    from .settings_image import Settings

    settings = settings or Settings()
    raw_at = [i for i, m in enumerate(messages) if m.name == "RAW"]
    if not raw_at:
        return None
    configs = [i for i, m in enumerate(messages) if m.name == "CONFIG" and i < raw_at[0]]
    if not configs:
        return None
    cfgmsg = messages[configs[-1]]
    raw = RawFrames.from_messages(messages)
    idx = np.arange(len(raw))
    gyro, accel, mag, valid, sat = _physical(raw, idx, cfgmsg, bool(settings.mode_9dof))
    out = reference.run(raw.t_ns * 1e-9, gyro, accel, mag, valid,
                        reference_settings(settings), sat)
    by_t = {m.t_us: m for m in messages if m.name == "ATTITUDE"}
    board_q = np.full((len(raw), 4), np.nan)
    for n in range(len(raw)):
        m = by_t.get(int(raw.t_ns[n] // 1000) % (1 << 32))
        if m is not None:
            board_q[n] = protocol.quat_from_q30(m.q_q30)
    return {"t_us": raw.t_ns // 1000, "ref_q": out.q, "ref_ypr_deg": out.ypr_deg,
            "board_q": board_q, "raw": raw, "config": cfgmsg}


def _score_reference(run: SimRun, analysis: Analysis) -> None:
    """ref_rms_deg / ref_max_deg: the board's ATTITUDE against the float64 reference fed the
    RAW samples the board sent, every sample (no settling: both start from the same one)."""
    ref = reference_of_stream(run.messages)
    if ref is None:
        return
    ok = ~np.isnan(ref["board_q"][:, 0])
    if not ok.any():
        return
    errors = attitude_errors_deg(ref["board_q"][ok], ref["ref_q"][ok])
    analysis.report.update(
        ref_samples=int(ok.sum()),
        ref_rms_deg={k: float(np.sqrt(np.mean(v ** 2))) for k, v in errors.items()},
        ref_max_deg={k: float(np.max(np.abs(v))) for k, v in errors.items()})


def _score_attitude(run: SimRun, analysis: Analysis, mpu: np.ndarray, rate_hz: float) -> None:
    att = [m for m in run.messages if m.name == "ATTITUDE"]
    if not att:
        return
    cfg = run.config
    t_ns = unwrap_u32(np.array([m.t_us for m in att], dtype=np.int64)) * 1000
    idx = match_nearest(t_ns, mpu["t_ns"].astype(np.int64), 0.5e9 / rate_hz)
    rows = _input_rows(idx, t_ns, mpu, cfg.row_rate_hz)
    truth = truth_at(cfg.scenario, rows / cfg.row_rate_hz, cfg.mag_field)
    q = protocol.quat_from_q30([m.q_q30 for m in att])
    ypr_field = protocol.deg_from_q16([m.ypr_deg_q16 for m in att])
    errors = attitude_errors_deg(q, truth.q)
    rms, mx = summarize_errors(errors, truth.t_s)
    own = wrap_deg(ypr_field - ypr_deg_from_quat(q / np.linalg.norm(q, axis=1, keepdims=True)))
    analysis.report.update(attitude_samples=len(att), rms_deg=rms, max_deg=mx,
                           ypr_vs_quat_max_deg=float(np.max(np.abs(own))))
    analysis.attitude = {"t_ns": t_ns, "row": rows, "q": q, "ypr_deg": ypr_field,
                         "flags": np.array([m.flags for m in att]),
                         "truth_ypr_deg": truth.ypr_deg}


CSV_COLUMNS = (
    ["t_s", "row", "truth_yaw_deg", "truth_pitch_deg", "truth_roll_deg",
     "accel_x", "accel_y", "accel_z", "gyro_x", "gyro_y", "gyro_z",
     "mag_x", "mag_y", "mag_z", "temp", "mag_flags",
     "q_w", "q_x", "q_y", "q_z", "yaw_deg", "pitch_deg", "roll_deg", "att_flags"])


def write_csv(run: SimRun, analysis: Analysis, path: Path) -> int:
    """One line per sample time (RAW and ATTITUDE frames joined on t_us); counts as sent,
    attitude in degrees and unit quaternions. Returns the number of lines."""
    lines: dict[int, dict] = {}
    raw = analysis.raw
    for i in range(len(raw)):
        lines.setdefault(int(raw.t_ns[i]), {"row": int(analysis.raw_rows[i])}).update({
            "accel": raw.accel[i], "gyro": raw.gyro[i], "mag": raw.mag[i],
            "temp": int(raw.temp[i]), "mag_flags": int(raw.mag_flags[i])})
    att = analysis.attitude
    for i in range(len(att.get("t_ns", []))):
        lines.setdefault(int(att["t_ns"][i]), {"row": int(att["row"][i])}).update({
            "q": att["q"][i], "ypr": att["ypr_deg"][i], "att_flags": int(att["flags"][i])})
    keys = sorted(lines)
    rows = np.array([lines[k]["row"] for k in keys], dtype=np.int64)
    truth = truth_at(run.config.scenario, rows / run.config.row_rate_hz, run.config.mag_field)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for n, k in enumerate(keys):
            d = lines[k]
            out = [f"{k * 1e-9:.6f}", d["row"], *(f"{a:.4f}" for a in truth.ypr_deg[n])]
            out += [*d["accel"], *d["gyro"], *d["mag"], d["temp"], d["mag_flags"]] \
                if "accel" in d else [""] * 11
            out += [*(f"{a:.7f}" for a in d["q"]), *(f"{a:.4f}" for a in d["ypr"]),
                    d["att_flags"]] if "q" in d else [""] * 8
            w.writerow(out)
    return len(keys)


def run_sim(cfg: SimConfig, out_csv: Path | None = None, keep_dir: Path | None = None) -> dict:
    """Simulate, analyse and (optionally) write the CSV; returns the report."""
    if keep_dir is not None:
        return _run_in(cfg, Path(keep_dir), out_csv)
    with tempfile.TemporaryDirectory(prefix="fixahrs-sim-") as d:
        return _run_in(cfg, Path(d), out_csv)


def _run_in(cfg: SimConfig, workdir: Path, out_csv: Path | None) -> dict:
    run = simulate(cfg, workdir)
    analysis = analyse(run)
    if out_csv is not None:
        try:
            write_csv(run, analysis, Path(out_csv))
        except OSError as e:
            raise FatalError(f"cannot write {out_csv}: {e.strerror}") from None
    return analysis.report
