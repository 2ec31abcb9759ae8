"""`fixahrs bench`: the filter's cost on the emulated AVR (issue 3, part 6).

- core_probes(): firmware/bench/bench_core.elf (the fixed-point core on 127 canned samples of
  the aerobatic scenario, two passes) on the emulator; its GPIOR0 probes 1 = update 9-DOF,
  2 = update 6-DOF, 3 = angles give the cycles of each call (docs/emulator.md); 4 and 5
  are update 9-DOF again with a board's alternating dt and at 1 kHz with a held field.
  float_probes(): the same for bench_float.elf, the float64 reference's equations in C
  `float` on the same AVR (a benchmark only; firmware/bench/bench_float.cpp).
- firmware_size(): flash and static RAM of build/<board>/fixahrs.elf (tools/avr_size.py).
- rate_trial() / max_rate(): the real firmware on the emulator, moving through a scenario
  (default `aerobatic`, the default sensor errors, 9-DOF: a level, noise-free board lets
  the filter's correction vanish and costs a few hundred cycles) at increasing `set rate`
  values, given as the board gets them at boot, from its EEPROM (settings_image.py, as
  replay.py does, so every sample of the trial runs at the rate under test; without an
  emulator that takes --eeprom, the image goes into the ELF, and without avr-objcopy the
  commands go on --uart-in),
  with RAW frames off and ATTITUDE at up to 200 Hz, so the UART is not the limit: a rate
  is sustained when the board counts no dropped data-ready (STATUS.dropped == 0) and the
  median sample (probe 11: from the sample's bytes in memory, read in the background since
  its data-ready, through calibration, filter and telemetry) fits in the period. Each
  trial also gives the share of the time the CPU is awake (the emulator's idle count).

firmware/bench/run_bench.py calls core_probes() for its table.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

from . import fxin, protocol
from .boards import board as lookup_board
from .build import _make, ensure_emulator, ensure_firmware
from .emulator import EmuOptions, read_uart, run_emulator
from .errors import FatalError
from .replay import eeprom_options, settings_method
from .paths import build_dir, repo_root
from .sensors import ROW_RATE_HZ, SensorErrors, sensor_rows
from .settings_image import (RATES_HZ, Settings, command_lines, eeprom_contents,
                             elf_with_eeprom, encode)

PROBES = {"1": "update9", "2": "update6", "3": "angles"}
# bench_core.elf's probe 4: update9 with dt alternating between two values, as a board's
PROBE_BOARD_DT = "4"
# probe 5: update9 at 1 kHz with the field renewed every tenth sample, as the AK8963's
PROBE_HELD_FIELD = "5"
PROBE_UPDATE, PROBE_SAMPLE = "10", "11"
BENCH_SECONDS = 5.0  # the bench programs halt after ~1.5 emulated s
TRIAL_SECONDS = 2.5  # per rate: the command, then two STATUS frames at the new rate
TRIAL_RATES_HZ = tuple(r for r in RATES_HZ if r >= 100)  # 100, 125, 200, 250, 500, 1000
# ATTITUDE at most this often in a trial: what 115200 baud carries with the STATUS frames
# (40-byte frames, docs/status.md). Faster, the line and not the CPU would set the limit.
TRIAL_ATTITUDE_MAX_HZ = 200
TRIAL_SCENARIO = "aerobatic"
# The emulated MPU-9250's sample clock in the trials, against nominal (a real chip's is
# within +-1%): sample intervals that are no whole number of microseconds, as on a board
TRIAL_MPU_CLOCK_PPM = 1370


def bench_elf(board: str, name: str) -> Path:
    """build/bench/<board>/<name>.elf, built (make -C firmware/bench) if needed."""
    b = lookup_board(board)
    _make("firmware/bench", f"BOARD={b.name}")
    elf = build_dir() / "bench" / b.name / f"{name}.elf"
    if not elf.is_file():
        raise FatalError(f"make succeeded but {elf} does not exist")
    return elf


def run_probes(board: str, elf: Path, seconds: float = BENCH_SECONDS) -> dict:
    """The emulator's `probes` for one run of elf (no input, no UART)."""
    b = lookup_board(board)
    res = run_emulator(EmuOptions(mcu=b.mcu, elf=Path(elf), seconds=seconds),
                       exe=ensure_emulator())
    return res.raw.get("probes", {})


def _stats(probe: dict, keys=("min", "median", "max")) -> dict:
    """A probe's figures (the emulator's report) as integers."""
    return {k: int(probe[k]) for k in keys}


def _named(probes: dict) -> dict:
    missing = [pid for pid in PROBES if pid not in probes]
    if missing:
        raise FatalError(f"the benchmark reported no probe {', '.join(missing)}")
    return {name: _stats(probes[pid], ("min", "median", "max", "count"))
            for pid, name in PROBES.items()}


def core_probes(board: str) -> dict:
    """Raw probe dict ({"1": {count, min, median, max}, ...}) of bench_core.elf."""
    return run_probes(board, bench_elf(board, "bench_core"))


def float_probes(board: str) -> dict:
    return run_probes(board, bench_elf(board, "bench_float"))


def firmware_size(board: str) -> dict:
    b = lookup_board(board)
    elf = ensure_firmware(b.name)
    out = subprocess.run([sys.executable, str(repo_root() / "tools" / "avr_size.py"), "--mcu",
                          b.mcu, "--json", str(elf)], capture_output=True, text=True)
    if out.returncode != 0:
        raise FatalError(f"tools/avr_size.py failed: {out.stderr.strip()[-500:]}")
    d = json.loads(out.stdout)
    return {"flash_bytes": int(d["flash_bytes"]), "ram_bytes": int(d["ram_bytes"])}


def rate_trial(board: str, rate_hz: int, seconds: float = TRIAL_SECONDS,
               workdir: Path | None = None, scenario: str = TRIAL_SCENARIO,
               mpu_clock_ppm: int = TRIAL_MPU_CLOCK_PPM, profile: Path | None = None) -> dict:
    """The firmware at rate_hz with RAW frames off and ATTITUDE at up to 200 Hz (every
    ceil(rate / 200)-th sample), through `scenario` (9-DOF), the MPU-9250's clock
    mpu_clock_ppm off nominal; with `profile`, the emulator writes its cycles per
    instruction there (docs/emulator.md)."""
    b = lookup_board(board)
    with tempfile.TemporaryDirectory(prefix="fixahrs-bench-") as tmp:
        d = Path(workdir or tmp)
        d.mkdir(parents=True, exist_ok=True)
        att_on = -(-rate_hz // TRIAL_ATTITUDE_MAX_HZ)
        settings = Settings(rate_hz=rate_hz, raw_on=0, att_on=att_on)
        rows = d / f"input-{rate_hz}.fxin"
        fxin.write_input(rows, sensor_rows(scenario, seconds + 0.5, SensorErrors(), 0,
                                           ROW_RATE_HZ, output_rate_hz=rate_hz))
        exe = ensure_emulator()
        kw = dict(mcu=b.mcu, elf=ensure_firmware(b.name), seconds=seconds, input=rows,
                  uart_out=d / f"uart-{rate_hz}.bin", mpu_clock_ppm=mpu_clock_ppm,
                  profile=profile)
        via = settings_method(exe)
        if via == "eeprom":
            image = d / f"eeprom-{rate_hz}.bin"
            image.write_bytes(eeprom_contents(settings, b.mcu))
            opts = eeprom_options(image, **kw)
        elif via == "elf":
            kw["elf"] = elf_with_eeprom(kw["elf"], encode(settings), d / f"fw-{rate_hz}.elf")
            opts = EmuOptions(**kw)
        else:
            uart_in = d / f"cmd-{rate_hz}.txt"
            uart_in.write_text("".join(f"{line}\n" for line in command_lines(settings)))
            opts = EmuOptions(**kw, uart_in=uart_in)
        res = run_emulator(opts, exe=exe)
        msgs, stats = protocol.read_all(read_uart(opts.uart_out))
    probes = res.raw.get("probes", {})
    if PROBE_SAMPLE not in probes:
        raise FatalError(f"the firmware reported no probe {PROBE_SAMPLE} at {rate_hz} Hz")
    configs = [m for m in msgs if m.name == "CONFIG"]
    statuses = [m for m in msgs if m.name == "STATUS"]
    att = [m for m in msgs if m.name == "ATTITUDE"]
    period = b.clock_hz / rate_hz
    sample = probes[PROBE_SAMPLE]
    dropped = statuses[-1].dropped if statuses else None
    raw_frames = sum(m.name == "RAW" for m in msgs)
    applied = bool(configs) and configs[-1].rate_hz == rate_hz and raw_frames == 0
    idle = res.raw.get("idle")
    return {
        "rate_hz": rate_hz,
        "period_cycles": int(period),
        "sample_cycles": _stats(sample, ("min", "median", "max", "count")),
        "update_cycles": _stats(probes[PROBE_UPDATE])
        if PROBE_UPDATE in probes else None,
        "cpu_share": sample["median"] / period,
        "cpu_share_max": sample["max"] / period,
        "status_cpu_permille": statuses[-1].cpu_permille if statuses else None,
        # the share of the time the CPU is awake (the emulator's count of the cycles it
        # sleeps, from the first sample on): the main loop, every interrupt, and the loop's
        # checks on each wake. STATUS cpu_permille counts the main loop alone.
        "awake_share": 1 - idle["sleep_cycles"] / idle["cycles"] if idle else None,
        "dropped": dropped,
        "applied": applied,
        "settings_via": via,
        "filter_flags": sorted({int(m.flags) for m in att}),
        # ATTITUDE frames the UART could not carry (the firmware drops them when its
        # transmit buffer is full; seq gaps): the line's limit, not the CPU's.
        "attitude_frames": len(att),
        "frames_lost": stats.seq_gaps,
        "scenario": scenario,
        "att_on": att_on,
        # The sample's read runs in the background from its data-ready on (hal/avr/twi.h),
        # so a long sample (one that also reads the AK8963) may run into the next period
        # without losing it: sustained means no data-ready lost, and the typical sample
        # shorter than the period.
        "sustained": applied and dropped == 0 and sample["median"] < period,
    }


def max_rate(board: str, rates=TRIAL_RATES_HZ) -> tuple[int | None, list[dict]]:
    """The highest rate of `rates` (tried in increasing order, stopping at the first that
    fails) that the board sustains, and every trial."""
    best, trials = None, []
    for r in sorted(rates):
        t = rate_trial(board, r)
        trials.append(t)
        if not t["sustained"]:
            break
        best = r
    return best, trials


def run_bench(board: str) -> dict:
    b = lookup_board(board)
    core = core_probes(b.name)
    cycles = _named(core)
    fcycles = _named(float_probes(b.name))
    best, trials = max_rate(b.name)
    at_100 = next((t for t in trials if t["rate_hz"] == 100), None)
    at_best = next((t for t in trials if t["rate_hz"] == best), None)
    report = {
        "board": b.name,
        "mcu": b.mcu,
        "clock_hz": b.clock_hz,
        "cycles": {k: _stats(v) for k, v in cycles.items()},
        "float_cycles": {k: _stats(v) for k, v in fcycles.items()},
        "samples": cycles["update9"]["count"],
        # the same updates with dt alternating 10013 / 10014 us, as a board's intervals do
        "cycles_board_dt": {"update9": _stats(core[PROBE_BOARD_DT])}
        if PROBE_BOARD_DT in core else None,
        # at 1 kHz, the field renewed every tenth update (its unit vector kept meanwhile)
        "cycles_1khz_held_field": {"update9": _stats(core[PROBE_HELD_FIELD])}
        if PROBE_HELD_FIELD in core else None,
        "speedup_vs_float": {k: round(fcycles[k]["median"] / cycles[k]["median"], 2)
                             for k in cycles},
        **firmware_size(b.name),
        "max_rate_hz": best,
        "cpu_share_100hz": None if at_100 is None else round(at_100["cpu_share"], 4),
        "status_cpu_permille_100hz": None if at_100 is None else at_100["status_cpu_permille"],
        # at max_rate_hz, the share of the time the CPU is awake (interrupts and all)
        "awake_share_max_rate": None if at_best is None or at_best["awake_share"] is None
        else round(at_best["awake_share"], 4),
        "rate_trials": trials,
    }
    return report
