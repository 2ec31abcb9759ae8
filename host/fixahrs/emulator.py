"""Run the emulated board, build/emu/fixahrs-emu (docs/emulator.md), and read what it left.

`run_emulator` starts the binary with the spec's options, optionally streams the input rows
into its stdin from a thread (so an hour-long run needs no file), and parses the JSON it
prints into an `EmuResult`. `read_model_log` and `read_uart` load its capture files.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from . import fxin
from .errors import FatalError
from .paths import emulator_binary

STDERR_TAIL_LINES = 20

# 32-byte little-endian records: u8 kind, u8 flags, u16 0, u32 row, u64 t_ns, i16 v[8].
MODEL_LOG_DTYPE = np.dtype([
    ("kind", "u1"), ("flags", "u1"), ("pad", "<u2"), ("row", "<u4"), ("t_ns", "<u8"),
    ("v", "<i2", (8,)),
])
assert MODEL_LOG_DTYPE.itemsize == 32
KIND_MPU, KIND_AK, KIND_EVENT = 1, 2, 3
# kind 1 v: ACCEL_X, ACCEL_Y, ACCEL_Z, TEMP, GYRO_X, GYRO_Y, GYRO_Z, 0
MPU_ACCEL, MPU_TEMP, MPU_GYRO = slice(0, 3), 3, slice(4, 7)
# kind 2 v: HX, HY, HZ, ST1, ST2; flags bit0 HOFL, bit1 discarded (the measurement was not
# stored: data protection while the firmware was reading, emu/model_log.h)
AK_H, AK_ST1, AK_ST2 = slice(0, 3), 3, 4
AK_FLAG_HOFL, AK_FLAG_DISCARDED = 0x01, 0x02
ROW_NONE = 0xFFFFFFFF  # a sample of the default scene, not of an input row
EVENTS = {1: "H_RESET", 2: "INJECTED_RESET", 3: "BUS_STUCK", 4: "BUS_RELEASED",
          5: "AK_SOFT_RESET"}
TIMINGS = ("odr", "rows")


@dataclass
class EmuOptions:
    """The emulator's command line, one field per option."""

    mcu: str  # atmega328p | atmega2560
    elf: Path
    seconds: float
    input: Path | str | None = None  # a FXIN0001 file, "-" for stdin, None: level and still
    timing: str = "odr"
    uart_out: Path | None = None
    uart_in: Path | None = None
    model_log: Path | None = None
    faults: tuple[str, ...] = ()  # mpu-absent, ak-absent, ak-lost@T, whoami=0xNN, stuck@T, reset@T
    realtime: bool = False
    ad0: int | None = None
    asa: tuple[int, int, int] | None = None
    mpu_clock_ppm: int = 0  # the MPU-9250's sample clock against nominal
    profile: Path | None = None  # cycles per instruction address (docs/emulator.md)
    trace: bool = False

    def argv(self, exe: Path) -> list[str]:
        if self.timing not in TIMINGS:
            raise FatalError(f"timing must be one of {', '.join(TIMINGS)}, not {self.timing!r}")
        args = [str(exe), "--mcu", self.mcu, "--elf", str(self.elf),
                "--seconds", repr(float(self.seconds)), "--timing", self.timing]
        if self.input is not None:
            args += ["--input", str(self.input)]
        for opt, value in (("--uart-out", self.uart_out), ("--uart-in", self.uart_in),
                           ("--model-log", self.model_log)):
            if value is not None:
                args += [opt, str(value)]
        for spec in self.faults:
            args += ["--fault", spec]
        if self.realtime:
            args.append("--realtime")
        if self.ad0 is not None:
            args += ["--ad0", str(int(self.ad0))]
        if self.asa is not None:
            args += ["--asa", ",".join(str(int(a)) for a in self.asa)]
        if self.mpu_clock_ppm:
            args += ["--mpu-clock", str(int(self.mpu_clock_ppm))]
        if self.profile is not None:
            args += ["--profile", str(self.profile)]
        if self.trace:
            args.append("--trace")
        return args


@dataclass
class EmuResult:
    """The JSON object the emulator prints on exit."""

    emulated_s: float
    wall_s: float
    cycles: int
    emulated_mhz: float
    mpu_samples: int
    mag_samples: int
    twi_bytes: int
    uart_bytes: int
    faults: list[Any] = field(default_factory=list)
    mpu_regs: list[int] = field(default_factory=list)
    ak_regs: list[int] = field(default_factory=list)
    raw: dict[str, Any] = field(default_factory=dict)  # the whole object, unknown keys too
    stderr: str = ""

    @classmethod
    def from_json(cls, obj: dict[str, Any], stderr: str = "") -> "EmuResult":
        missing = [k for k in ("emulated_s", "wall_s", "cycles", "emulated_mhz")
                   if k not in obj]
        if missing:
            raise FatalError(f"the emulator's result lacks {', '.join(missing)}")
        return cls(
            emulated_s=float(obj["emulated_s"]), wall_s=float(obj["wall_s"]),
            cycles=int(obj["cycles"]), emulated_mhz=float(obj["emulated_mhz"]),
            mpu_samples=int(obj.get("mpu_samples", 0)),
            mag_samples=int(obj.get("mag_samples", 0)),
            twi_bytes=int(obj.get("twi_bytes", 0)), uart_bytes=int(obj.get("uart_bytes", 0)),
            faults=list(obj.get("faults", [])), mpu_regs=list(obj.get("mpu_regs", [])),
            ak_regs=list(obj.get("ak_regs", [])), raw=obj, stderr=stderr)


def _tail(text: str, lines: int = STDERR_TAIL_LINES) -> str:
    return "\n".join(text.rstrip().splitlines()[-lines:])


def _parse_result(stdout: str) -> dict[str, Any]:
    try:
        return json.loads(stdout)
    except json.JSONDecodeError:
        pass
    for line in reversed(stdout.strip().splitlines()):  # tolerate chatter before the object
        if line.lstrip().startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                break
    raise FatalError(f"the emulator printed no JSON result; its stdout ended with:\n"
                     f"{_tail(stdout)}")


def run_emulator(opts: EmuOptions, rows: Iterable[np.ndarray] | None = None,
                 exe: Path | None = None, timeout_s: float | None = None,
                 on_start: Callable[[subprocess.Popen], object] | None = None) -> EmuResult:
    """Run one emulation to its end. With `rows`, the input is streamed through stdin
    (opts.input is set to "-"); the rows may run past opts.seconds, the surplus is dropped.
    `on_start` gets the process as soon as it runs (a caller that may have to stop it)."""
    exe = Path(exe) if exe is not None else emulator_binary()
    if not exe.is_file():
        raise FatalError(f"the emulator {exe} does not exist; build it with `make -C emu`")
    if not Path(opts.elf).is_file():
        raise FatalError(f"the firmware {opts.elf} does not exist")
    if rows is not None:
        opts.input = "-"
    argv = opts.argv(exe)
    with tempfile.TemporaryFile("w+b") as out, tempfile.TemporaryFile("w+b") as err:
        try:
            proc = subprocess.Popen(argv, stdin=subprocess.PIPE if rows is not None else
                                    subprocess.DEVNULL, stdout=out, stderr=err)
        except OSError as e:
            raise FatalError(f"cannot start the emulator {exe}: {e}") from None
        if on_start is not None:
            on_start(proc)
        feeder_error: list[BaseException] = []
        feeder = None
        if rows is not None:
            feeder = threading.Thread(target=_feed, args=(proc.stdin, rows, feeder_error),
                                      daemon=True)
            feeder.start()
        try:
            code = proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
            raise FatalError(f"the emulator did not finish within {timeout_s} s") from None
        finally:
            if feeder is not None:
                feeder.join(timeout=5)
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode("utf-8", "replace")
        stderr = err.read().decode("utf-8", "replace")
    if code != 0:
        how = f"was killed by signal {-code}" if code < 0 else f"exited with status {code}"
        raise FatalError(f"the emulator {how}: {' '.join(argv[1:])}\n{_tail(stderr)}")
    if feeder_error:
        raise FatalError(f"streaming the input rows failed: {feeder_error[0]}")
    return EmuResult.from_json(_parse_result(stdout), stderr)


def _feed(pipe, rows: Iterable[np.ndarray], errors: list[BaseException]) -> None:
    try:
        fxin.write_input(pipe, rows)
    except (BrokenPipeError, ValueError) as e:
        # The emulator stops reading once its seconds are up; a closed pipe is its end.
        if isinstance(e, ValueError) and "closed" not in str(e):
            errors.append(e)
    except BaseException as e:  # reported by the caller, not lost in the thread
        errors.append(e)
    finally:
        try:
            pipe.close()
        except BrokenPipeError:
            pass


def read_model_log(path: str | Path) -> np.ndarray:
    """The model log as a structured array (fields kind, flags, row, t_ns, v[8])."""
    path = Path(path)
    data = path.read_bytes() if path.exists() else b""
    usable = len(data) - len(data) % MODEL_LOG_DTYPE.itemsize  # a record cut at exit
    return np.frombuffer(data[:usable], dtype=MODEL_LOG_DTYPE)


def read_uart(path: str | Path) -> bytes:
    path = Path(path)
    return path.read_bytes() if path.exists() else b""
