"""The bit-exact host twin of the firmware's filter core (firmware/core), through ctypes.

`make -C firmware/twin` compiles the same C++ sources the firmware links into
build/host/libfixahrs_twin.so (it is built on demand, incrementally). Everything here
works on int arrays exactly as the board does: gyro, accelerometer and field counts in BODY
axes (docs/frames.md), dt in microseconds, the quaternion in Q2.30 and the angles in degrees
Q16.16 (the ATTITUDE wire format, docs/protocol.md).

    settings = TwinSettings(gyro_fs=1, accel_fs=1)
    out = run(gyro, accel, mag, mag_valid, dt_us, settings)   # TwinRun of arrays

`TwinSettings.reference()` gives the float settings that make host/fixahrs/reference.py
run the same filter (the integer gains as the core reads them).
"""

from __future__ import annotations

import ctypes
import math
import subprocess
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import FatalError
from .paths import build_dir, repo_root

API_VERSION = 1
GYRO_LSB_PER_DPS = (131.0, 65.5, 32.8, 16.4)
ACCEL_LSB_PER_G = (16384.0, 8192.0, 4096.0, 2048.0)
Q30 = float(1 << 30)
Q16 = float(1 << 16)

_i16p = np.ctypeslib.ndpointer(dtype=np.int16, flags="C_CONTIGUOUS")
_i32p = np.ctypeslib.ndpointer(dtype=np.int32, flags="C_CONTIGUOUS")
_u32p = np.ctypeslib.ndpointer(dtype=np.uint32, flags="C_CONTIGUOUS")
_u16p = np.ctypeslib.ndpointer(dtype=np.uint16, flags="C_CONTIGUOUS")
_u8p = np.ctypeslib.ndpointer(dtype=np.uint8, flags="C_CONTIGUOUS")


def library_path(ubsan: bool = False):
    name = "libfixahrs_twin_ubsan.so" if ubsan else "libfixahrs_twin.so"
    return build_dir() / "host" / name


def _make(ubsan: bool) -> None:
    cmd = ["make", "--no-print-directory", "-C", "firmware/twin"] + (["ubsan"] if ubsan else [])
    try:
        proc = subprocess.run(cmd, cwd=repo_root(), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, errors="replace")
    except FileNotFoundError:
        raise FatalError("make is not installed; it is needed to build the twin") from None
    if proc.returncode != 0:
        tail = "\n".join(proc.stdout.splitlines()[-25:])
        raise FatalError(f"`{' '.join(cmd[2:])}` failed with status {proc.returncode}:\n{tail}")


@lru_cache(maxsize=2)
def library(ubsan: bool = False) -> ctypes.CDLL:
    """Build (if needed) and load the twin; `ubsan` loads the -fsanitize=undefined build,
    which aborts the process on any undefined behaviour (signed overflow, bad shifts)."""
    _make(ubsan)
    lib = ctypes.CDLL(str(library_path(ubsan)))
    lib.fxt_api_version.restype = ctypes.c_int
    if lib.fxt_api_version() != API_VERSION:
        raise FatalError("the twin library does not match host/fixahrs/twin.py; rebuild it")
    size_t = ctypes.c_size_t
    lib.fxt_state_size.restype = size_t
    sigs = {
        "fxt_default_settings": [_i32p],
        "fxt_init": [ctypes.c_void_p, _i32p],
        "fxt_update_many": [ctypes.c_void_p, size_t, _i16p, _i16p, _i16p, _u8p, _u32p,
                            _i32p, _i32p, _u8p, _i32p],
        "fxt_get_quaternion": [ctypes.c_void_p, _i32p],
        "fxt_angles_many": [size_t, _i32p, ctypes.c_int32, _i32p],
        "fxt_rsqrt_many": [size_t, _u32p, _u16p, _u8p],
        "fxt_sqrt_many": [size_t, _u32p, _u16p],
        "fxt_atan2_many": [size_t, _i32p, _i32p, _i32p],
        "fxt_asin_many": [size_t, _i16p, _i32p],
        "fxt_ak8963_to_chip_many": [size_t, _i16p, _i16p],
        "fxt_chip_to_body_many": [size_t, _i16p, _i16p],
        "fxt_asa_adjust_many": [size_t, _i16p, _u8p, _i16p],
        "fxt_calibrate_many": [size_t, ctypes.c_void_p, _i16p],
        "fxt_calibrate_body_many": [size_t, ctypes.c_void_p, _i16p],
    }
    for name, args in sigs.items():
        fn = getattr(lib, name)
        fn.argtypes = args
        fn.restype = None
    return lib


@dataclass(frozen=True)
class TwinSettings:
    """fx::AhrsFxSettings (firmware/core/ahrs_fx.h); the defaults are the core's."""

    gyro_fs: int = 1
    accel_fs: int = 1
    beta_q16: int = 1486
    zeta_q24: int = 2536
    accel_rejection_mg: int = 200
    declination_deg_q16: int = 0

    def as_array(self) -> np.ndarray:
        return np.array([self.gyro_fs, self.accel_fs, self.beta_q16, self.zeta_q24,
                         self.accel_rejection_mg, self.declination_deg_q16], dtype=np.int32)

    @property
    def gyro_rad_per_count(self) -> float:
        return math.radians(1.0 / GYRO_LSB_PER_DPS[self.gyro_fs])

    @property
    def accel_g_per_count(self) -> float:
        return 1.0 / ACCEL_LSB_PER_G[self.accel_fs]

    def reference(self):
        """The reference.MadgwickSettings of the same filter."""
        from .reference import MadgwickSettings

        return MadgwickSettings(beta=self.beta_q16 / Q16, zeta=self.zeta_q24 / float(1 << 24),
                                declination_deg=self.declination_deg_q16 / Q16,
                                accel_rejection_g=self.accel_rejection_mg / 1000.0)


def default_settings() -> TwinSettings:
    out = np.zeros(6, dtype=np.int32)
    library().fxt_default_settings(out)
    return TwinSettings(*(int(v) for v in out))


@dataclass
class TwinRun:
    q_q30: np.ndarray  # (n, 4) int32
    ypr_deg_q16: np.ndarray  # (n, 3) int32
    flags: np.ndarray  # (n,) uint8
    gyro_bias_q16: np.ndarray  # (n, 3) int32, counts Q16

    @property
    def q(self) -> np.ndarray:
        return self.q_q30 / Q30

    @property
    def ypr_deg(self) -> np.ndarray:
        return self.ypr_deg_q16 / Q16


def _i16x3(a, n) -> np.ndarray:
    a = np.ascontiguousarray(np.asarray(a), dtype=np.int64).reshape(n, 3)
    if a.min(initial=0) < -32768 or a.max(initial=0) > 32767:
        raise ValueError("counts must fit int16")
    return np.ascontiguousarray(a, dtype=np.int16)


class Twin:
    """One filter state (fx::AhrsFx) in host memory; update it sample block by block."""

    def __init__(self, settings: TwinSettings | None = None, ubsan: bool = False):
        self.lib = library(ubsan)
        self.settings = settings or TwinSettings()
        self._state = ctypes.create_string_buffer(self.lib.fxt_state_size())
        self.lib.fxt_init(self._state, self.settings.as_array())

    def update(self, gyro, accel, mag=None, mag_valid=None, dt_us=10_000) -> TwinRun:
        gyro = np.asarray(gyro)
        n = len(gyro)
        g = _i16x3(gyro, n)
        a = _i16x3(accel, n)
        m = np.zeros((n, 3), np.int16) if mag is None else _i16x3(mag, n)
        mv = np.ascontiguousarray(_valid_of(mag, mag_valid, n), dtype=np.uint8)
        dt = np.ascontiguousarray(np.broadcast_to(np.asarray(dt_us, dtype=np.uint32), (n,)))
        out = TwinRun(np.zeros((n, 4), np.int32), np.zeros((n, 3), np.int32),
                      np.zeros(n, np.uint8), np.zeros((n, 3), np.int32))
        self.lib.fxt_update_many(self._state, n, g, a, m, mv, dt, out.q_q30, out.ypr_deg_q16,
                                 out.flags, out.gyro_bias_q16)
        return out

    def quaternion_q30(self) -> np.ndarray:
        q = np.zeros(4, np.int32)
        self.lib.fxt_get_quaternion(self._state, q)
        return q


def run(gyro, accel, mag=None, mag_valid=None, dt_us=10_000,
        settings: TwinSettings | None = None, ubsan: bool = False) -> TwinRun:
    """A fresh filter over n samples of body-axis counts; the first sample only
    initialises (its dt is ignored)."""
    return Twin(settings, ubsan).update(gyro, accel, mag, mag_valid, dt_us)


# --- the core's fixed-point functions, vectorised ---------------------------------------


def angles_deg_q16(q_q30, declination_deg_q16: int = 0) -> np.ndarray:
    q = np.ascontiguousarray(np.asarray(q_q30, dtype=np.int32).reshape(-1, 4))
    out = np.zeros((len(q), 3), np.int32)
    library().fxt_angles_many(len(q), q, int(declination_deg_q16), out)
    return out


def rsqrt_q15(x) -> tuple[np.ndarray, np.ndarray]:
    x = np.ascontiguousarray(np.asarray(x, dtype=np.uint32).ravel())
    y = np.zeros(len(x), np.uint16)
    k = np.zeros(len(x), np.uint8)
    library().fxt_rsqrt_many(len(x), x, y, k)
    return y, k


def sqrt_int(x) -> np.ndarray:
    """fx::sqrt_q30_to_q15: the integer square root of a uint32 (Q30 in, Q15 out)."""
    x = np.ascontiguousarray(np.asarray(x, dtype=np.uint32).ravel())
    y = np.zeros(len(x), np.uint16)
    library().fxt_sqrt_many(len(x), x, y)
    return y


def atan2_deg_q16(y, x) -> np.ndarray:
    y = np.ascontiguousarray(np.asarray(y, dtype=np.int32).ravel())
    x = np.ascontiguousarray(np.asarray(x, dtype=np.int32).ravel())
    out = np.zeros(len(y), np.int32)
    library().fxt_atan2_many(len(y), y, x, out)
    return out


def asin_deg_q16(s_q15) -> np.ndarray:
    s = np.ascontiguousarray(np.asarray(s_q15, dtype=np.int16).ravel())
    out = np.zeros(len(s), np.int32)
    library().fxt_asin_many(len(s), s, out)
    return out


def ak8963_to_chip(v) -> np.ndarray:
    v = _i16x3(v, len(np.atleast_2d(v)))
    out = np.zeros_like(v)
    library().fxt_ak8963_to_chip_many(len(v), v, out)
    return out


def chip_to_body(v) -> np.ndarray:
    v = _i16x3(v, len(np.atleast_2d(v)))
    out = np.zeros_like(v)
    library().fxt_chip_to_body_many(len(v), v, out)
    return out


# calibration_apply's inputs (core/calibration.h): the two Q14 matrices, the per-range
# counts of calibration_prepare, and one sample in chip axes.
CAL_RECORD = np.dtype([("accel_m", "<i2", 9), ("mag_m", "<i2", 9), ("gyro_bias", "<i2", 3),
                       ("accel_offset", "<i2", 3), ("mag_offset", "<i2", 3),
                       ("gsens_q16", "<i2", 9), ("has_gsens", "u1"), ("accel", "<i2", 3),
                       ("gyro", "<i2", 3), ("mag", "<i2", 3)])


def calibrate(records: np.ndarray) -> np.ndarray:
    """calibration_apply on CAL_RECORD records: (n, 9) int16, accel, gyro, mag."""
    rec = np.ascontiguousarray(np.asarray(records).astype(CAL_RECORD))
    out = np.zeros((len(rec), 9), np.int16)
    library().fxt_calibrate_many(len(rec), rec.ctypes.data_as(ctypes.c_void_p), out)
    return out


def calibrate_body(records: np.ndarray) -> np.ndarray:
    """calibration_apply_body on CAL_RECORD records, their accel and gyro as the MPU-9250's
    big-endian bytes: (n, 6) int16, accel and gyro in body axes."""
    rec = np.ascontiguousarray(np.asarray(records).astype(CAL_RECORD))
    out = np.zeros((len(rec), 6), np.int16)
    library().fxt_calibrate_body_many(len(rec), rec.ctypes.data_as(ctypes.c_void_p), out)
    return out


def asa_adjust(h, asa) -> np.ndarray:
    h = np.ascontiguousarray(np.asarray(h, dtype=np.int16).ravel())
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(asa, dtype=np.uint8), h.shape))
    out = np.zeros_like(h)
    library().fxt_asa_adjust_many(len(h), h, a, out)
    return out


# --- the same filter on the emulated AVR (firmware/bench/bench_uart.cpp) -----------------

UART_OUT_RECORD = np.dtype([("tag", "u1"), ("q_q30", "<i4", 4), ("ypr_deg_q16", "<i4", 3),
                            ("flags", "u1"), ("gyro_bias_q16", "<i4", 3)])
UART_IN_RECORD = np.dtype([("tag", "u1"), ("gyro", "<i2", 3), ("accel", "<i2", 3),
                           ("mag", "<i2", 3), ("mag_valid", "u1"), ("dt_us", "<u4")])


def _valid_of(mag, mag_valid, n: int) -> np.ndarray:
    """Each sample's field validity: as given, or else every sample's when there is a field."""
    if mag_valid is None:
        return np.full(n, mag is not None)
    return np.broadcast_to(np.asarray(mag_valid).astype(bool), (n,))


def encode_uart_input(gyro, accel, mag, mag_valid, dt_us, settings: TwinSettings) -> bytes:
    """The host -> board byte stream of bench_uart.cpp: 'C' settings, n 'S' samples, 'E'."""
    n = len(gyro)
    c = settings
    head = (b"C" + bytes([c.gyro_fs, c.accel_fs]) + int(c.beta_q16).to_bytes(2, "little")
            + int(c.zeta_q24).to_bytes(2, "little")
            + int(c.accel_rejection_mg).to_bytes(2, "little")
            + int(c.declination_deg_q16).to_bytes(4, "little", signed=True))
    rec = np.zeros(n, UART_IN_RECORD)
    rec["tag"] = ord("S")
    rec["gyro"] = _i16x3(gyro, n)
    rec["accel"] = _i16x3(accel, n)
    rec["mag"] = 0 if mag is None else _i16x3(mag, n)
    rec["mag_valid"] = _valid_of(mag, mag_valid, n)
    rec["dt_us"] = np.broadcast_to(np.asarray(dt_us, dtype=np.uint32), (n,))
    return head + rec.tobytes() + b"E"


def decode_uart_output(data: bytes, n: int) -> TwinRun:
    """The board -> host stream: 'B', 'K', n 'R' records, 'E'."""
    if data[:2] != b"BK":
        raise FatalError(f"bench_uart did not start with 'BK' (got {data[:8]!r})")
    body = data[2:2 + n * UART_OUT_RECORD.itemsize]
    if len(body) != n * UART_OUT_RECORD.itemsize or data[2 + len(body):3 + len(body)] != b"E":
        raise FatalError(f"bench_uart sent {len(data)} bytes; expected {n} records and 'E'")
    rec = np.frombuffer(body, UART_OUT_RECORD)
    if np.any(rec["tag"] != ord("R")):
        raise FatalError("bench_uart output is out of step (a record without its 'R')")
    return TwinRun(rec["q_q30"].copy(), rec["ypr_deg_q16"].copy(), rec["flags"].copy(),
                   rec["gyro_bias_q16"].copy())


def avr_session(data: bytes, board: str = "uno", seconds: float = 1.0, workdir=None,
                timeout_s: float = 900.0) -> bytes:
    """Feeds `data` to build/bench/<board>/bench_uart.elf on the emulator (1 Mbaud) and
    returns every byte the AVR sent. Builds the bench programs and the emulator first."""
    import json
    import tempfile
    from pathlib import Path

    from .boards import board as lookup_board
    from .build import ensure_emulator

    b = lookup_board(board)
    emu = ensure_emulator()
    cmd = ["make", "--no-print-directory", "-C", "firmware/bench", f"BOARD={b.name}"]
    proc = subprocess.run(cmd, cwd=repo_root(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True)
    if proc.returncode != 0:
        raise FatalError(f"`{' '.join(cmd[2:])}` failed:\n{proc.stdout[-2000:]}")
    elf = build_dir() / "bench" / b.name / "bench_uart.elf"
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(workdir or tmp)
        d.mkdir(parents=True, exist_ok=True)
        (d / "uart_in.bin").write_bytes(data)
        res = subprocess.run([str(emu), "--mcu", b.mcu, "--elf", str(elf), "--seconds",
                              f"{seconds:.3f}", "--uart-in", str(d / "uart_in.bin"),
                              "--uart-out", str(d / "uart_out.bin")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             timeout=timeout_s)
        if res.returncode != 0:
            raise FatalError(f"the emulator failed ({res.returncode}): {res.stderr[-1000:]}")
        json.loads(res.stdout)
        return (d / "uart_out.bin").read_bytes()


def run_on_avr(gyro, accel, mag, mag_valid, dt_us, settings: TwinSettings | None = None,
               board: str = "uno", workdir=None) -> TwinRun:
    """Runs the vectors through bench_uart on the emulated board; same result type as run()."""
    settings = settings or TwinSettings()
    n = len(gyro)
    data = encode_uart_input(gyro, accel, mag, mag_valid, dt_us, settings)
    # Emulated time: 66 bytes at 1 Mbaud and ~20k cycles per sample, with margin.
    seconds = 0.2 + n * (66 * 10e-6 + 20e-3 / 16) * 1.5
    return decode_uart_output(avr_session(data, board, seconds, workdir), n)


# op code -> (operand dtype, result dtype) of bench_uart's 'M' command
MATH_OPS = {
    "rsqrt": (1, np.dtype([("n", "<u4")]), np.dtype([("y", "<u2"), ("k", "u1")])),
    "sqrt": (2, np.dtype([("n", "<u4")]), np.dtype([("r", "<u2")])),
    "atan2": (3, np.dtype([("y", "<i4"), ("x", "<i4")]), np.dtype([("r", "<i4")])),
    "asin": (4, np.dtype([("s", "<i2")]), np.dtype([("r", "<i4")])),
    "angles": (5, np.dtype([("q", "<i4", 4), ("dec", "<i4")]), np.dtype([("r", "<i4", 3)])),
    "mul_ss": (6, np.dtype([("a", "<i2"), ("b", "<i2")]), np.dtype([("r", "<i4")])),
    "mul_su": (7, np.dtype([("a", "<i2"), ("b", "<u2")]), np.dtype([("r", "<i4")])),
    "mul_uu": (8, np.dtype([("a", "<u2"), ("b", "<u2")]), np.dtype([("r", "<u4")])),
    "axes": (9, np.dtype([("h", "<i2", 3), ("asa", "u1", 3)]),
             np.dtype([("chip", "<i2", 3), ("body", "<i2", 3), ("adj", "<i2", 3)])),
    "calibrate": (10, CAL_RECORD, np.dtype([("accel", "<i2", 3), ("gyro", "<i2", 3),
                                            ("mag", "<i2", 3)])),
    "calibrate_body": (11, CAL_RECORD, np.dtype([("accel", "<i2", 3), ("gyro", "<i2", 3)])),
}


def math_on_avr(op: str, operands: np.ndarray, board: str = "uno") -> np.ndarray:
    """Evaluates one core function on the emulated AVR for each operand record (a structured
    array of MATH_OPS[op][1]); returns the structured results."""
    code, in_dt, out_dt = MATH_OPS[op]
    ops = np.asarray(operands).astype(in_dt)
    rec = np.zeros(len(ops), np.dtype([("tag", "u1"), ("op", "u1"), ("v", in_dt)]))
    rec["tag"] = ord("M")
    rec["op"] = code
    rec["v"] = ops
    seconds = 0.2 + len(ops) * ((rec.itemsize + out_dt.itemsize + 1) * 10e-6 + 4e-3 / 16) * 1.5
    out = avr_session(b"" + rec.tobytes() + b"E", board, seconds)
    if out[:1] != b"B":
        raise FatalError("bench_uart did not start with 'B'")
    body = out[1:1 + len(ops) * (1 + out_dt.itemsize)]
    res = np.frombuffer(body, np.dtype([("tag", "u1"), ("v", out_dt)]))
    if len(res) != len(ops) or np.any(res["tag"] != ord("M")):
        raise FatalError(f"bench_uart answered {len(res)} of {len(ops)} math requests")
    return res["v"].copy()
