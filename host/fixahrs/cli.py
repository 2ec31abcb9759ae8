"""The `fixahrs` command line: parses options, calls a command module, prints the result.

Every command is wrapped by `fatal_errors`, so a FatalError prints `error: <message>` on
stderr and exits with status 2 (errors.py). Add a command with `@app.command()` and
`@fatal_errors`.
"""

from __future__ import annotations

import enum
import functools
import json
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.table import Table

from . import __version__
from .boards import BOARDS
from .errors import EXIT_FATAL, FatalError
from .trajectory import SCENARIOS, MagField

app = typer.Typer(no_args_is_help=True, add_completion=False, rich_markup_mode="markdown",
                  help="Host tools for the fixahrs AHRS: build, emulate, decode and judge.")


# Choices as enums, built from the tables, so --help lists them.
BoardName = enum.Enum("BoardName", {n: n for n in BOARDS}, type=str)
ScenarioName = enum.Enum("ScenarioName", {n: n for n in SCENARIOS}, type=str)
FrameName = enum.Enum("FrameName", {n: n for n in ("ned", "nwu", "enu")}, type=str)


def fatal_errors(fn):
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FatalError as e:
            print(f"error: {e}", file=sys.stderr)
            raise typer.Exit(EXIT_FATAL) from None
    return wrapper


def _version(value: bool):
    if value:
        print(f"fixahrs {__version__}")
        raise typer.Exit()


@app.callback()
def main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                      help="Print the version and exit.")):
    """Host tools for the fixahrs AHRS."""


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if hasattr(obj, "item") and callable(obj.item):  # numpy scalars
        return obj.item()
    if hasattr(obj, "tolist"):
        return obj.tolist()
    return obj


def _emit(report: dict, json_out: bool, table) -> None:
    """One JSON object on stdout, or the report's rich table."""
    if json_out:
        print(json.dumps(report))
    else:
        Console().print(table(report))


def _sim_table(r: dict) -> Table:
    t = Table(title=f"fixahrs sim: {r['board']}, {r['scenario']}, {r['emulated_s']:g} s",
              show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("speed", f"{r['emulated_mhz']:.1f} MHz emulated, {r['wall_s']:.2f} s wall "
              f"({r['host_wall_s']:.2f} s with build and analysis)")
    t.add_row("samples", f"{r['samples']} of {r['expected_samples']} expected at "
              f"{r['rate_hz']:g} Hz")
    t.add_row("dropped", f"{r['dropped']} unsent model samples; board counts "
              f"{r['board_dropped']}")
    t.add_row("raw mismatches", f"{r['raw_mismatches']} ({r['raw_unmatched']} unmatched, "
              f"{r['mag_checked']} mag values checked)")
    if r["model_count_mismatches"] is not None:
        t.add_row("model vs datasheet", f"{r['model_count_mismatches']} samples differ, "
                  f"max {r['model_count_max_lsb']} LSB")
    s = r["stream"]
    t.add_row("stream", f"{s['frames']} frames, {s['crc_errors']} CRC errors, "
              f"{s['resyncs']} resyncs, {s['seq_gaps']} lost by seq")
    t.add_row("status", ", ".join(r["status"]) if r["status"] else
              ("none received" if r["status"] is None else "clear"))
    t.add_row("faults", ", ".join(r["faults"]) or "none")
    for text in r["texts"]:
        t.add_row("text", text)
    if r["rms_deg"] is not None:
        for key, label in (("rms_deg", "rms"), ("max_deg", "max")):
            e = r[key]
            t.add_row(f"vs truth, {label} (after {r['settle_s']:g} s)",
                      f"yaw {e['yaw']:.3f}, pitch {e['pitch']:.3f}, roll {e['roll']:.3f}, "
                      f"total {e['total']:.3f} deg")
        for key, label in (("ref_rms_deg", "rms"), ("ref_max_deg", "max")):
            e = r.get(key)
            if e is not None:
                t.add_row(f"vs float64 reference, {label}",
                          f"yaw {e['yaw']:.4f}, pitch {e['pitch']:.4f}, roll {e['roll']:.4f} deg")
    else:
        t.add_row("attitude", f"{r['attitude_samples']} ATTITUDE frames")
    return t


def _replay_table(r: dict) -> Table:
    t = Table(title=f"fixahrs sim: {r['board']}, replay of {r['input']}", show_header=False)
    t.add_column("what", style="bold")
    t.add_column("value")
    t.add_row("recording", f"{r['rows']} rows, {r['kind']}"
              + (f", frame {r['frame']}" if r["frame"] else "")
              + f", {r['file_rate_hz']:.4g} Hz median")
    t.add_row("board", f"{r['rate_hz']} Hz, +-{r['gyro_range_dps']} dps, "
              f"+-{r['accel_range_g']} g (settings via {r['settings_via']})")
    t.add_row("samples", f"{r['samples']} of {r['rows']} rows; dropped {r['dropped']} "
              f"(board counts {r['board_dropped']})")
    t.add_row("saturated", f"{r['saturated']} samples ({r['saturated_gyro']} gyro, "
              f"{r['saturated_accel']} accel)")
    if r["timing_error_max_us"] is not None:
        t.add_row("timing", f"data-ready within {r['timing_error_max_us']:.1f} us of each "
                  f"row's time (board clock {r['clock_offset_us']:.0f} us behind)")
    t.add_row("raw mismatches", f"{r['raw_mismatches']} vs the model, "
              f"{r['model_count_mismatches']} model vs datasheet")
    if r.get("capture_mismatches") is not None:
        t.add_row("vs capture", f"{r['capture_mismatches']} RAW frames differ; attitude "
                  f"{r['capture_attitude_mismatches']}")
    for key, label in (("ref", "board vs reference"), ("", "board vs truth"),
                       ("ref_truth", "reference vs truth")):
        k = f"{key}_" if key else ""
        if r[f"{k}rms_deg"] is not None:
            t.add_row(label, f"rms {r[f'{k}rms_deg']:.4f}, max {r[f'{k}max_deg']:.4f} deg")
    if r["attitude_samples"] == 0:
        t.add_row("attitude", "no ATTITUDE frames: board figures are null")
    for note in r["notes"]:
        t.add_row("note", note)
    for text in r["texts"]:
        t.add_row("text", text)
    return t


def _replay(board, input_file, frame, gyro_range, accel_range, columns, fault, json_out,
            out, keep, generated_only):
    from .recording import parse_columns
    from .replay import ReplayConfig, run_replay

    if generated_only:
        raise FatalError("--ideal and --stream are for generated runs, not --input")
    cfg = ReplayConfig(input=input_file, board=board,
                       frame=frame.value if frame is not None else None,
                       gyro_range_dps=gyro_range, accel_range_g=accel_range,
                       columns=parse_columns(columns), faults=tuple(fault))
    _emit(_jsonable(run_replay(cfg, out_csv=out, keep_dir=keep)), json_out, _replay_table)


@app.command()
@fatal_errors
def sim(
    board: BoardName = typer.Option("uno", help="The emulated board."),
    scenario: ScenarioName = typer.Option("static", help="The motion the board goes through."),
    seconds: float = typer.Option(10.0, min=0.001, help="Emulated seconds."),
    seed: int = typer.Option(0, help="Seed of the sensor noise."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    out: Optional[Path] = typer.Option(None, help="Write the per-sample log as CSV."),
    fault: list[str] = typer.Option([], help="Inject a fault (emulator spec), repeatable."),
    ideal: bool = typer.Option(False, help="Sensors without errors."),
    stream: bool = typer.Option(False, help="Pipe the input rows instead of writing a file."),
    keep: Optional[Path] = typer.Option(None, help="Keep the run's files in this directory."),
    field_ut: float = typer.Option(50.0, help="Geomagnetic field strength, uT."),
    inclination_deg: float = typer.Option(60.0, help="Field inclination, positive down."),
    declination_deg: float = typer.Option(0.0, help="Field declination, positive east."),
    mpu_clock: int = typer.Option(0, "--mpu-clock", min=-20000, max=20000,
                                  help="The MPU-9250's sample clock against nominal, ppm "
                                  "(a chip's is within +-1 %): intervals as a board's."),
    input_file: Optional[Path] = typer.Option(
        None, "--input", help="Replay this recording (CSV, or a `fixahrs log` capture) "
        "instead of a scenario; --scenario, --seconds, --seed and the field are not used."),
    frame: Optional[FrameName] = typer.Option(
        None, help="With --input: the CSV's axes and earth frame (docs/frames.md, "
        "Recordings); default ned."),
    gyro_range: Optional[float] = typer.Option(
        None, help="With --input: gyro full scale, dps (default: the smallest holding the "
        "file's peaks)."),
    accel_range: Optional[float] = typer.Option(
        None, help="With --input: accel full scale, g (default: the smallest holding the "
        "file's peaks)."),
    columns: list[str] = typer.Option(
        [], help="With --input: name=COLUMN pairs, comma-separated or repeated, e.g. "
        "t_s=stamp,gyro_x_dps=wx."),
):
    """Run the firmware on the emulated board through a scenario, or replay a recording
    with --input, and judge what it sent.

    Exits 0 whenever the run completed (the numbers tell how well); 2 if the build or the
    emulator failed, or the recording is unusable. Attitude figures against the truth ignore
    the first 5 s while the filter converges.
    """
    if input_file is not None:
        _replay(board.value, input_file, frame, gyro_range, accel_range, columns, fault,
                json_out, out, keep, ideal or stream)
        return
    from .sim import SimConfig, run_sim

    cfg = SimConfig(board=board.value, scenario=scenario.value, seconds=seconds, seed=seed,
                    faults=tuple(fault), ideal=ideal, stream=stream,
                    mag_field=MagField(field_ut, inclination_deg, declination_deg),
                    mpu_clock_ppm=mpu_clock)
    _emit(_jsonable(run_sim(cfg, out_csv=out, keep_dir=keep)), json_out, _sim_table)


# --- bench, check (bench.py, check.py) ------------------------------------------------------

@app.command()
@fatal_errors
def bench(
    board: BoardName = typer.Option(..., help="The emulated board."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
):
    """Measure the filter on the emulated AVR: cycles of update9/update6/angles (fixed point
    and the same algorithm in float), flash and RAM, and the highest 9-DOF rate sustained."""
    from .bench import run_bench

    r = _jsonable(run_bench(board.value))
    if json_out:
        print(json.dumps(r))
        return
    t = Table(title=f"fixahrs bench: {r['board']} ({r['mcu']}, {r['clock_hz'] / 1e6:g} MHz)")
    for col in ("call", "fixed min", "median", "max", "float min", "median", "max", "x"):
        t.add_column(col, justify="right")
    for k in ("update9", "update6", "angles"):
        c, f = r["cycles"][k], r["float_cycles"][k]
        t.add_row(k, *(str(c[s]) for s in ("min", "median", "max")),
                  *(str(f[s]) for s in ("min", "median", "max")),
                  f"{r['speedup_vs_float'][k]:g}")
    for key, name in (("cycles_board_dt", "board dt"), ("cycles_1khz_held_field", "1 kHz held")):
        if r.get(key):
            c = r[key]["update9"]
            t.add_row(name, *(str(c[s]) for s in ("min", "median", "max")), "", "", "", "")
    Console().print(t)
    print("board dt: update9 with dt alternating 10013 / 10014 us; 1 kHz held: update9 at "
          "1 kHz with the field renewed every tenth update")
    print(f"flash {r['flash_bytes']} B, RAM {r['ram_bytes']} B static")
    for tr in r["rate_trials"]:
        s = tr["sample_cycles"]
        awake = "" if tr.get("awake_share") is None else \
            f", CPU awake {100 * tr['awake_share']:.1f} %"
        print(f"{tr['rate_hz']:5d} Hz: sample {s['median']} median / {s['max']} max of "
              f"{tr['period_cycles']} cycles ({100 * tr['cpu_share']:.1f} % median{awake}), "
              f"dropped {tr['dropped']}, ATTITUDE lost on the UART {tr['frames_lost']}: "
              + ("sustained" if tr["sustained"] else "NOT sustained"))
    awake = "" if r.get("awake_share_max_rate") is None else \
        f" (the CPU awake {100 * r['awake_share_max_rate']:.1f} % of the time there)"
    print(f"max 9-DOF rate: {r['max_rate_hz']} Hz{awake}; at 100 Hz one sample takes "
          f"{100 * r['cpu_share_100hz']:.1f} % of the CPU")


@app.command()
@fatal_errors
def check(
    log_file: Path = typer.Argument(..., metavar="LOG", help="A `fixahrs log` capture "
                                    "(FILE.bin; FILE.csv reads the .bin beside it) or an "
                                    "emulator's uart.bin."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
):
    """Replay a logged RAW + ATTITUDE stream through the twin and the float64 reference:
    board vs twin (bit-exact expected: mismatching samples per axis) and board vs
    reference (rms / max deg per axis). Exit 0 when the twin agrees on every sample, 1
    when any differs or nothing could be compared."""
    from .check import check_log

    r = _jsonable(check_log(log_file))
    if json_out:
        print(json.dumps(r))
    else:
        print(f"{r['log']}: {r['raw_frames']} RAW frames in {r['segments']} segment(s), "
              f"{r['compared']} with ATTITUDE" + (" (started mid-stream)" if r["started_cold"]
                                                  else ""))
        if r["compared"]:
            m = r["twin_mismatches"]
            print("board vs twin: mismatching samples " + ", ".join(
                f"{k} {m[k]}" for k in ("yaw", "pitch", "roll", "q")))
            for key, label in (("ref_rms_deg", "rms"), ("ref_max_deg", "max")):
                e = r[key]
                print(f"board vs reference {label}: " + ", ".join(
                    f"{k} {e[k]:.4f}" for k in ("yaw", "pitch", "roll", "total")) + " deg")
        print(f"assumed: {r['assumed']}")
    ok = r["compared"] > 0 and r["twin_mismatches"]["any"] == 0
    raise typer.Exit(0 if ok else 1)


# --- the link: log, cmd, flash, bt-setup ----------------------------------------------------

def _stderr() -> Console:
    return Console(stderr=True)


def _progress_bar(seconds: Optional[float]):
    """A rich progress display on stderr and the callback that feeds it."""
    from rich.progress import (BarColumn, Progress, SpinnerColumn, TextColumn,
                               TimeElapsedColumn)

    columns = [SpinnerColumn(), TextColumn("[bold]log[/]")]
    if seconds:
        columns.append(BarColumn())
    columns += [TimeElapsedColumn(), TextColumn("{task.fields[stats]}")]
    bar = Progress(*columns, console=_stderr(), transient=False)
    task = bar.add_task("log", total=seconds or None, stats="waiting for the board")

    def update(p) -> None:
        bar.update(task, completed=p.elapsed_s if seconds else None,
                   stats=f"{p.frames} frames  {p.rate_hz:6.1f} Hz  {p.errors} errors  "
                         f"{p.bytes / 1024:.1f} KiB")
    return bar, update


@app.command()
@fatal_errors
def log(
    port: Optional[str] = typer.Option(
        None, help="Serial port, socket://host:port or fd:N; found by USB id if omitted."),
    sim: Optional[BoardName] = typer.Option(
        None, help="Log the emulated board (level and still) instead of a port."),
    baud: int = typer.Option(115200, help="Baud rate of the port."),
    seconds: Optional[float] = typer.Option(
        None, min=0.001, help="Stop after this long (with --sim: emulated seconds, "
                              "default 10). Without it: until Ctrl-C or a disconnect."),
    out: Path = typer.Option(..., help="The CSV; the raw capture goes beside it as .bin."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    cmd: list[str] = typer.Option([], "--cmd", help="Send this command first, "
                                  "e.g. 'set rate 200' (repeatable)."),
    realtime: bool = typer.Option(False, help="With --sim: pace the emulator to the clock."),
):
    """Record the board's binary stream: a CSV row per intact frame, and the exact bytes.

    Exit status 0 when the log ran to its end (seconds, the emulated run, Ctrl-C); 1 when
    the link went away mid-log (the files then hold every frame that arrived intact); 2
    for an error before logging (no port, a refused --cmd).
    """
    from .link import find_port, open_link
    from .logger import log_link, log_sim

    if port is not None and sim is not None:
        raise FatalError("give --port or --sim, not both")
    bar, update = _progress_bar(seconds if sim is None else None)
    if sim is not None:
        with bar:
            result = log_sim(sim.value, seconds or 10.0, out, realtime=realtime,
                             progress=update, commands=cmd)
    else:
        with open_link(port or find_port(), baud) as link, bar:
            result = log_link(link, out, seconds, commands=cmd, progress=update)
    report = result.report()
    for r in result.replies:
        print(f"{r.command}: {r}", file=sys.stderr)
    if json_out:
        print(json.dumps(_jsonable(report)))
    rate = f", {report['frame_rate_hz']:g} frames per board second" \
        if report["frame_rate_hz"] else ""
    print(f"log: {result.message}; {report['frames']} frames{rate}, {report['damaged']} "
          f"damaged, {report['seq_gaps']} lost by seq -> {result.csv}, {result.capture}",
          file=sys.stderr)
    raise typer.Exit(result.exit_code)


@app.command(context_settings={"ignore_unknown_options": True})
@fatal_errors
def cmd(
    words: list[str] = typer.Argument(..., help="The command line, e.g. set rate 200; "
                                      "several separated by ';'."),
    port: Optional[str] = typer.Option(
        None, help="Serial port, socket://host:port or fd:N; found by USB id if omitted."),
    baud: int = typer.Option(115200, help="Baud rate of the port."),
    timeout: float = typer.Option(2.0, help="Seconds to wait for each answer."),
    wait: bool = typer.Option(True, help="Wait for the board to stream before sending "
                              "(opening an Uno's port resets it)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
):
    """Send a command line to the board and print its answer (OK ... or ERR ...).

    `fixahrs cmd "set rate 200; save"` sends both over one opening of the port: opening an
    Uno's port resets it, so a setting made by one `fixahrs cmd` is gone by the next unless
    saved in the same one. Stops at the first ERR. Exit status 0 when every answer is OK,
    1 for an ERR, 2 when no answer came.
    """
    from .commands import CommandClient
    from .link import find_port, open_link

    lines = [ln.strip() for ln in " ".join(words).split(";") if ln.strip()]
    if not lines:
        raise FatalError("no command given")
    answers = []
    with open_link(port or find_port(), baud) as link:
        client = CommandClient(link, mode="auto")
        if wait:
            client.wait_ready()
        for line in lines:
            reply = client.command(line, timeout)
            config = client.configs[-1] if client.configs else None
            answers.append({"command": line, "ok": reply.ok, "text": reply.text,
                            "config": config.values if config else None})
            if not json_out:
                if config is not None:
                    print("CONFIG " + " ".join(f"{k}={v}" for k, v in config.values.items()))
                print(reply)
            if not reply.ok:
                break
    if json_out:
        print(json.dumps(_jsonable(answers[0] if len(lines) == 1 else answers)))
    raise typer.Exit(0 if answers[-1]["ok"] else 1)


@app.command()
@fatal_errors
def flash(
    board: BoardName = typer.Option(..., help="The board, which sets the chip and the "
                                    "bootloader protocol."),
    port: Optional[str] = typer.Option(None, help="Serial port; found by USB id if omitted."),
    hex_file: Optional[Path] = typer.Option(None, "--hex", help="Write this Intel HEX "
                                            "instead of building the firmware."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
):
    """Build the firmware and write it with avrdude through the board's bootloader, as the
    Arduino IDE does; avrdude reads it back and verifies it."""
    from .flash import flash as run_flash

    with _stderr().status(f"flashing the {board.value}..."):
        result = run_flash(board.value, port, hex_file)
    if json_out:
        print(json.dumps(_jsonable(result.report())))
    else:
        print(f"flashed {result.hex} to the {result.board} on {result.port}: "
              f"{result.verified_bytes} bytes verified")


@app.command("bt-setup")
@fatal_errors
def bt_setup(
    port: str = typer.Option(..., help="The serial port the HC-06's UART is wired to."),
    name: Optional[str] = typer.Option(None, help="New Bluetooth name (up to 20 chars)."),
    pin: Optional[str] = typer.Option(None, help="New pairing PIN (4 digits)."),
    baud: int = typer.Option(115200, help="The rate to set (the firmware's UART rate)."),
    current_baud: int = typer.Option(9600, help="The rate the module runs at now "
                                     "(9600 from the factory)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
):
    """Set an HC-06's name, PIN and baud rate with AT commands, checking every answer.

    The module must not be paired (LED blinking). It answers each command after a second
    of silence, so this takes a few seconds.
    """
    from .hc06 import bt_setup as run_setup
    from .link import open_link

    with open_link(port, current_baud) as link:
        result = run_setup(link, name=name, pin=pin, baud=baud, current_baud=current_baud)
    if json_out:
        print(json.dumps(result.report()))
        return
    for step in result.steps:
        print(f"{step.command:<20} {step.reply}")
    print(f"HC-06 {result.version} on {result.port}: now at {result.baud} baud"
          + (f", name {result.name}" if result.name else "")
          + (f", PIN {result.pin}" if result.pin else ""))


# --- analysis: allan, study (cli_analysis.py) -------------------------------------------
from .cli_analysis import register as _register_analysis  # noqa: E402

_register_analysis(app, fatal_errors)

# --- calibration: calibrate ..., declination (cli_calibration.py) ------------------------
from .cli_calibration import register as _register_calibration  # noqa: E402

_register_calibration(app, fatal_errors)
