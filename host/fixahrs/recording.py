"""Recordings to replay: a CSV of physical samples, or a raw capture of the board's stream.

CSV (docs/host.md, "Replay"): a header line, then one row per sample, comma-separated (tab
and semicolon are recognised too); blank lines and lines starting with `#` are skipped.

| quantity | canonical name | unit | required |
|---|---|---|---|
| time | `t_s` | s | yes |
| gyro | `gyro_x_dps`, `gyro_y_dps`, `gyro_z_dps` | deg/s | yes |
| accelerometer (specific force) | `accel_x_g`, `accel_y_g`, `accel_z_g` | g | yes |
| magnetometer | `mag_x_ut`, `mag_y_ut`, `mag_z_ut` | uT | yes (all zero: no field) |
| temperature | `temp_c` | deg C | no (25 C) |
| truth quaternion | `q_w`, `q_x`, `q_y`, `q_z` | - | no |
| truth angles | `yaw_deg`, `pitch_deg`, `roll_deg` | deg | no |

Names match case-insensitively after splitting them into words (`_`, `-`, `.`, spaces and
case changes are all the same), through the aliases in `ALIASES` (`gx`, `Gyroscope X`,
`acc_y`, `Time`, `timestamp`, ...). A unit may be given in brackets (`Gyroscope X (deg/s)`,
`accel_x [g]`) or as the last word (`gyro_x_dps`); a unit other than the one above is an
error that says what to convert, and so is a column whose magnitudes show another unit
(accel near 9.8: m/s^2; field near 0.5: gauss; time steps of 10: ms; gyro 57 times too small
for the motion the accelerometer shows: rad/s). `columns` maps quantities to header names
explicitly and takes precedence. The truth and the axes follow the recording's `--frame`
(docs/frames.md, "Recordings"); `frames.from_recording` converts them once.

Raw capture: the exact bytes `fixahrs log` received (COBS frames, docs/protocol.md). RAW
frames give the counts, CONFIG frames the ranges, rate and ASA they were taken with; counts
are turned back into the physical value at the centre of their quantisation step, so the
emulated chips, quantising as the datasheets say (counts.py), give the same counts back.

Every problem with a file is a FatalError naming the line and the column; nothing runs.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import counts, protocol
from .errors import FatalError
from .frames import RECORDING_FRAMES, ak_to_chip, from_recording, rotation_from_quat
from .frames import recording_rotation_from_euler

AXES = ("x", "y", "z")
REQUIRED = ("t_s",
            "gyro_x_dps", "gyro_y_dps", "gyro_z_dps",
            "accel_x_g", "accel_y_g", "accel_z_g",
            "mag_x_ut", "mag_y_ut", "mag_z_ut")
OPTIONAL = ("temp_c", "q_w", "q_x", "q_y", "q_z", "yaw_deg", "pitch_deg", "roll_deg")
CANONICAL = REQUIRED + OPTIONAL
QUAT = ("q_w", "q_x", "q_y", "q_z")
EULER = ("yaw_deg", "pitch_deg", "roll_deg")
DEFAULT_TEMP_C = 25.0

# --- names --------------------------------------------------------------------------------

# The words before the axis letter, per sensor; "gyro x", "gyrox" and "gx" all match.
_GYRO = ("gyro", "gyroscope", "gyr", "angular velocity", "angular rate", "rate", "omega",
         "w", "g")
_ACCEL = ("accel", "accelerometer", "acc", "acceleration", "specific force", "a")
_MAG = ("mag", "magnetometer", "magn", "magnetic field", "magnetic", "compass", "m")
_TRUTH = ("", "truth ", "true ", "ref ", "reference ", "gt ", "ground truth ")


def _axis_aliases(prefixes, axis):
    out = set()
    for p in prefixes:
        out.add(f"{p} {axis}")
        if " " not in p:
            out.add(f"{p}{axis}")
    return out


def _build_aliases() -> dict[str, set[str]]:
    a: dict[str, set[str]] = {"t_s": {"t", "time", "timestamp", "timestamps", "seconds", "sec",
                                      "time stamp", "elapsed", "elapsed time"}}
    for ax in AXES:
        a[f"gyro_{ax}_dps"] = _axis_aliases(_GYRO, ax)
        a[f"accel_{ax}_g"] = _axis_aliases(_ACCEL, ax)
        a[f"mag_{ax}_ut"] = _axis_aliases(_MAG, ax)
    a["temp_c"] = {"temp", "temperature", "imu temp", "imu temperature", "die temp"}
    for c in "wxyz":
        a[f"q_{c}"] = {f"{t}{q} {c}" for t in _TRUTH
                       for q in ("q", "quat", "quaternion", "orientation", "attitude")}
        a[f"q_{c}"] |= {f"{t}q{c}" for t in _TRUTH}
    for name in ("yaw", "pitch", "roll"):
        a[f"{name}_deg"] = {f"{t}{name}" for t in _TRUTH}
    return a


def _words(name: str) -> list[str]:
    """Lower-case words of a name: split at non-alphanumerics and at camelCase humps
    (GyroX -> gyro x), but not inside a unit word (uT)."""
    out = []
    for tok in re.findall(r"[A-Za-z0-9µμ°]+", name):
        if tok.lower() in _ALL_UNIT_WORDS:
            out.append(tok.lower())
        else:
            out += re.sub(r"([a-z])([A-Z])", r"\1 \2", tok).lower().split()
    return out


# What each quantity's unit may be written as (lower case, spaces removed), and the units
# people use instead, with the conversion the file needs.
_UNIT_OK = {
    "t": {"s", "sec", "secs", "second", "seconds"},
    "gyro": {"dps", "deg/s", "°/s", "degs", "degrees/s", "degree/s", "deg/sec", "degps",
             "degpersec", "deg.s-1", "degs-1"},
    "accel": {"g", "gs", "gee", "g0", "gn"},
    "mag": {"ut", "µt", "μt", "utesla", "microtesla", "microteslas"},
    "temp": {"c", "°c", "degc", "celsius", "degreesc"},
    "q": set(),
    "angle": {"deg", "degrees", "degree", "°"},
}
_UNIT_OTHER = {
    "t": {"ms": "milliseconds: divide by 1000", "msec": "milliseconds: divide by 1000",
          "us": "microseconds: divide by 1e6", "µs": "microseconds: divide by 1e6",
          "usec": "microseconds: divide by 1e6", "ns": "nanoseconds: divide by 1e9",
          "min": "minutes: multiply by 60"},
    "gyro": {"rad/s": "rad/s: multiply by 57.29578", "rads": "rad/s: multiply by 57.29578",
             "rps": "rad/s: multiply by 57.29578", "rad/sec": "rad/s: multiply by 57.29578",
             "mdps": "millidegrees/s: divide by 1000"},
    "accel": {"m/s^2": "m/s^2: divide by 9.80665", "m/s2": "m/s^2: divide by 9.80665",
              "m/s²": "m/s^2: divide by 9.80665", "ms2": "m/s^2: divide by 9.80665",
              "mps2": "m/s^2: divide by 9.80665", "ms-2": "m/s^2: divide by 9.80665",
              "m.s-2": "m/s^2: divide by 9.80665", "mg": "milli-g: divide by 1000"},
    "mag": {"g": "gauss: multiply by 100", "gauss": "gauss: multiply by 100",
            "ga": "gauss: multiply by 100", "mg": "milligauss: divide by 10",
            "mgauss": "milligauss: divide by 10", "nt": "nanotesla: divide by 1000",
            "mt": "millitesla: multiply by 1000", "t": "tesla: multiply by 1e6"},
    "temp": {"f": "Fahrenheit", "°f": "Fahrenheit", "k": "kelvin: subtract 273.15"},
    "angle": {"rad": "radians: multiply by 57.29578", "radians": "radians: multiply by 57.29578"},
}
_UNIT_WORDS = {  # a unit written as the name's last word (gyro_x_dps, time_ms)
    "t": {"s", "sec", "ms", "us", "ns"}, "gyro": {"dps", "rads", "rps", "mdps"},
    "accel": {"g", "mps2", "ms2", "mg"}, "mag": {"ut", "gauss", "nt", "mt", "mg"},
    "temp": {"c", "degc", "f", "k"}, "angle": {"deg", "rad"}, "q": set(),
}
_ALL_UNIT_WORDS = set().union(*_UNIT_WORDS.values())


def _kind(canon: str) -> str:
    if canon == "t_s":
        return "t"
    return { "gy": "gyro", "ac": "accel", "ma": "mag", "te": "temp",
            "q_": "q"}.get(canon[:2], "angle")


ALIASES = _build_aliases()
_LOOKUP: dict[str, str] = {}
for _canon, _names in ALIASES.items():
    for _n in _names:
        _LOOKUP.setdefault(_n, _canon)


@dataclass(frozen=True)
class Header:
    text: str  # as in the file
    index: int  # 0-based column
    key: str  # the words of its name, unit removed
    unit: str | None  # lower case, no spaces


def _split_unit(text: str) -> tuple[str, str | None]:
    m = re.match(r"^(.*?)\s*[\(\[\{]([^\)\]\}]*)[\)\]\}]\s*$", text)
    if m:
        return m.group(1), m.group(2).strip().lower().replace(" ", "")
    return text, None


def _resolve(text: str) -> tuple[str | None, str | None]:
    """(canonical name, unit) of a header cell or of a --columns name; (None, None) if unknown.
    The unit is the bracketed one, else a unit word ending the name (gyro_x_dps)."""
    base, unit = _split_unit(text.strip())
    words = _words(base)
    key = " ".join(words)
    if key in _LOOKUP:
        return _LOOKUP[key], unit
    if len(words) > 1 and unit is None:
        head = " ".join(words[:-1])
        if head in _LOOKUP and words[-1] in _UNIT_WORDS[_kind(_LOOKUP[head])]:
            return _LOOKUP[head], words[-1]
    return None, None


def _check_declared_unit(canon: str, h: Header, where: str) -> None:
    """where: 'FILE line N' of the header."""
    if h.unit is None or h.unit == "":
        return
    kind = _kind(canon)
    if h.unit in _UNIT_OK[kind]:
        return
    want = {"t": "seconds", "gyro": "deg/s", "accel": "g", "mag": "uT", "temp": "deg C",
            "q": "no unit", "angle": "degrees"}[kind]
    other = _UNIT_OTHER.get(kind, {}).get(h.unit)
    hint = f"it is in {other}" if other else f"'{h.unit}' is not {want}"
    raise FatalError(f"{where}, column '{h.text}': {canon} is read in {want}; {hint}")


# --- the result ---------------------------------------------------------------------------


@dataclass
class Recording:
    """A recording ready to replay: rows in the MPU-9250's chip axes, as FXIN0001 holds them
    (t_s from the file's first row, gyro dps, accel g, mag uT, temp C)."""

    path: Path
    kind: str  # "csv" or "capture"
    frame: str | None  # the CSV's convention; None for a capture (chip axes by nature)
    rows: np.ndarray  # (n, 11): t_s (0 at the first row), gyro, accel, mag, temp; chip axes
    t0_s: float  # the first row's time in the file
    truth_q: np.ndarray | None = None  # (n, 4) body -> NED, w >= 0
    columns: dict[str, str] = field(default_factory=dict)  # canonical -> header used
    notes: list[str] = field(default_factory=list)
    # Captures only: what the board reported.
    rate_hz: int | None = None  # CONFIG rate_hz
    gyro_fs: int | None = None
    accel_fs: int | None = None
    asa: tuple[int, int, int] | None = None
    mag_bits: int = 16
    raw: dict[str, np.ndarray] = field(default_factory=dict)  # counts, flags, t_us, seq
    attitude: dict[str, np.ndarray] = field(default_factory=dict)  # t_us, q_q30, flags
    from_boot: bool = False  # the capture starts at the board's boot

    def __len__(self) -> int:
        return len(self.rows)

    @property
    def t_s(self) -> np.ndarray:
        return self.rows[:, counts.COL_T]

    @property
    def has_field(self) -> bool:
        return bool(np.any(self.rows[:, counts.COL_MAG] != 0.0))


def is_capture(data: bytes) -> bool:
    """A capture has 0x00 frame delimiters; a CSV, being text, never has a NUL."""
    return b"\x00" in data[:65536]


def load(path: str | Path, frame: str | None = None, columns: dict[str, str] | None = None,
         gyro_fs: int | None = None, accel_fs: int | None = None) -> Recording:
    """Read a CSV or a raw capture (told apart by their bytes). gyro_fs / accel_fs are only
    used by a capture without a CONFIG frame."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise FatalError(f"cannot read {path}: {e.strerror}") from None
    if not data.strip():
        raise FatalError(f"{path} is empty")
    if is_capture(data):
        if frame not in (None, "ned"):
            raise FatalError(f"{path} is a raw capture, in the chip's own axes: "
                             f"--frame does not apply to it")
        if columns:
            raise FatalError(f"{path} is a raw capture: --columns does not apply to it")
        return load_capture(path, data, gyro_fs, accel_fs)
    return load_csv(path, data, frame or "ned", columns or {})


# --- CSV ----------------------------------------------------------------------------------


def parse_columns(specs) -> dict[str, str]:
    """`--columns` values, `name=COL,name=COL` (repeatable) -> {canonical name: COL}."""
    out: dict[str, str] = {}
    for spec in specs or ():
        for part in str(spec).split(","):
            if not part.strip():
                continue
            if "=" not in part:
                raise FatalError(f"--columns wants name=COLUMN pairs, not {part.strip()!r}")
            name, col = (s.strip() for s in part.split("=", 1))
            canon, _ = _resolve(name)
            if canon is None:
                raise FatalError(f"--columns: {name!r} is not a quantity; use one of "
                                 f"{', '.join(CANONICAL)}")
            if not col:
                raise FatalError(f"--columns: no column given for {name}")
            out[canon] = col
    return out


def _delimiter(header_line: str) -> str:
    return max(",\t;", key=header_line.count) if any(c in header_line for c in ",\t;") \
        else ","


def _headers(cells: list[str], columns: dict[str, str], where: str) -> dict[str, Header]:
    """Canonical name -> the header cell that holds it."""
    cells = [c.strip().lstrip("\ufeff") for c in cells]
    by_text = {}
    for i, c in enumerate(cells):
        by_text.setdefault(c.lower(), i)
    found: dict[str, Header] = {}
    explicit = set()
    for canon, col in columns.items():
        i = by_text.get(col.strip().lower())
        if i is None:
            raise FatalError(f"{where}: --columns names '{col}' for {canon}, but the "
                             f"header has {', '.join(repr(c) for c in cells)}")
        _, unit = _resolve(cells[i])
        found[canon] = Header(cells[i], i, canon, _split_unit(cells[i])[1] or unit)
        explicit.add(i)
    for i, c in enumerate(cells):
        if i in explicit:
            continue
        canon, unit = _resolve(c)
        if canon is None or canon in columns:
            continue
        if canon in found:
            raise FatalError(f"{where}: columns '{found[canon].text}' and '{c}' both "
                             f"look like {canon}; pick one with --columns {canon}=NAME")
        found[canon] = Header(c, i, canon, unit)
    for canon, h in found.items():
        _check_declared_unit(canon, h, where)
    missing = [c for c in REQUIRED if c not in found]
    if missing:
        examples = "; ".join(f"{m}: e.g. {', '.join(sorted(ALIASES[m], key=len)[:3])}"
                             for m in missing[:3])
        raise FatalError(f"{where}: no column for {', '.join(missing)} ({examples}); "
                         f"name it in the header or map it with --columns {missing[0]}=NAME")
    for group in (QUAT, EULER):
        have = [c for c in group if c in found]
        if have and len(have) != len(group):
            lack = [c for c in group if c not in found]
            raise FatalError(f"{where}: truth column(s) {', '.join(have)} without "
                             f"{', '.join(lack)}; give all of {', '.join(group)} or none")
    return found


def load_csv(path: Path, data: bytes, frame: str = "ned",
             columns: dict[str, str] | None = None) -> Recording:
    if frame not in RECORDING_FRAMES:
        raise FatalError(f"--frame must be one of {', '.join(RECORDING_FRAMES)}, not {frame!r}")
    where = str(path)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FatalError(f"{where}: not a text CSV (byte {e.start} is not UTF-8) and not a "
                         f"raw capture") from None
    lines = re.split(r"\r\n|\n|\r", text)  # line breaks only, so line numbers are the editor's
    header_at = next((i for i, ln in enumerate(lines)
                      if ln.strip() and not ln.lstrip().startswith("#")), None)
    if header_at is None:
        raise FatalError(f"{where}: no header line")
    delim = _delimiter(lines[header_at])
    header_cells = next(csv.reader([lines[header_at]], delimiter=delim))
    heads = _headers(header_cells, columns or {}, f"{where} line {header_at + 1}")
    wanted = [c for c in CANONICAL if c in heads]
    values: list[list[float]] = []
    line_no: list[int] = []
    ncols = len(header_cells)
    for n, ln in enumerate(lines[header_at + 1:], start=header_at + 2):
        if not ln.strip() or ln.lstrip().startswith("#"):
            continue
        cells = next(csv.reader([ln], delimiter=delim))
        if len(cells) < ncols and not all(heads[c].index < len(cells) for c in wanted):
            raise FatalError(f"{where} line {n}: {len(cells)} cells, the header has {ncols}")
        row = []
        for c in wanted:
            h = heads[c]
            cell = cells[h.index].strip()
            try:
                v = float(cell)
            except ValueError:
                what = "is empty" if not cell else f"{cell!r} is not a number"
                raise FatalError(f"{where} line {n}, column '{h.text}': {what}") from None
            if not np.isfinite(v):
                raise FatalError(f"{where} line {n}, column '{h.text}': "
                                 f"{'NaN' if np.isnan(v) else 'infinite'} value")
            row.append(v)
        values.append(row)
        line_no.append(n)
    if len(values) < 2:
        raise FatalError(f"{where}: {len(values)} data row(s); a replay needs at least two")
    arr = np.array(values, dtype=float)
    col = {c: arr[:, i] for i, c in enumerate(wanted)}
    lines_arr = np.array(line_no)
    _check_time(col["t_s"], heads["t_s"], lines_arr, where)

    vec = lambda name, unit: np.stack([col[f"{name}_{a}_{unit}"] for a in AXES], axis=-1)  # noqa: E731
    gyro, accel, mag = vec("gyro", "dps"), vec("accel", "g"), vec("mag", "ut")
    notes: list[str] = []
    _check_accel(accel, heads, where)
    if _check_mag(mag, heads, where):
        notes.append("the magnetometer columns are all zero: the board sees no field")
    _check_gyro(gyro, accel, col["t_s"], heads, where)
    truth = None
    if "q_w" in col:
        q = np.stack([col[c] for c in QUAT], axis=-1)
        norm = np.linalg.norm(q, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 0.01)
        if len(bad):
            i = int(bad[0])
            raise FatalError(f"{where} line {lines_arr[i]}, columns "
                             f"'{heads['q_w'].text}'..'{heads['q_z'].text}': the truth "
                             f"quaternion has norm {norm[i]:.4g}, not 1")
        truth = rotation_from_quat(q / norm[:, None])
        if "yaw_deg" in col:
            notes.append("truth: both a quaternion and angles; the quaternion is used")
    elif "yaw_deg" in col:
        ypr = np.stack([col[c] for c in EULER], axis=-1)
        truth = recording_rotation_from_euler(frame, ypr)
        _check_truth_angles(truth, gyro, col["t_s"], heads, where)
    gyro_c, accel_c, mag_c, q_ned = from_recording(frame, gyro, accel, mag, truth)
    t = col["t_s"]
    temp = col.get("temp_c", np.full(len(t), DEFAULT_TEMP_C))
    rows = np.column_stack([t - t[0], gyro_c, accel_c, mag_c, temp])
    return Recording(path=path, kind="csv", frame=frame, rows=rows, t0_s=float(t[0]),
                     truth_q=q_ned, columns={c: heads[c].text for c in wanted}, notes=notes)


def _check_time(t: np.ndarray, h: Header, lines: np.ndarray, where: str) -> None:
    step = np.diff(t)
    bad = np.flatnonzero(step <= 0)
    if len(bad):
        i = int(bad[0]) + 1
        how = "repeats" if step[i - 1] == 0 else "goes back from"
        raise FatalError(f"{where} line {lines[i]}, column '{h.text}': time {t[i]:.9g} "
                         f"{how} {t[i - 1]:.9g} on line {lines[i - 1]}; time must increase")
    med = float(np.median(step))
    hz = 1.0 / med
    if med >= 0.5:
        guess = ("milliseconds" if med < 500 else "microseconds" if med < 5e5
                 else "nanoseconds")
        scale = {"milliseconds": 1e-3, "microseconds": 1e-6, "nanoseconds": 1e-9}[guess]
        raise FatalError(f"{where} column '{h.text}': rows are {med:g} apart (median): as "
                         f"seconds that is {hz:.3g} Hz, below the board's 10 Hz; it looks like "
                         f"{guess} ({1 / (med * scale):.4g} Hz). Give time in seconds")
    if med > 0.1 + 1e-9:
        raise FatalError(f"{where} column '{h.text}': rows are {med:g} s apart (median, "
                         f"{hz:.3g} Hz); the board samples at 10 to 1000 Hz")
    if med < 1.0 / 8000:
        raise FatalError(f"{where} column '{h.text}': rows are {med * 1e6:.3g} us apart "
                         f"(median); faster than the MPU-9250's 8 kHz: is time in seconds?")


def _cols(heads, name):
    return f"'{heads[f'{name}_x_' + _UNITS[name]].text}'..'{heads[f'{name}_z_' + _UNITS[name]].text}'"


_UNITS = {"gyro": "dps", "accel": "g", "mag": "ut"}


def _check_accel(accel: np.ndarray, heads, where: str) -> None:
    med = float(np.median(np.linalg.norm(accel, axis=1)))
    if 0.3 <= med <= 3.0:
        return
    if 4.0 <= med <= 40.0:
        looks = "m/s^2 (divide by 9.80665 to get g)"
    elif 200.0 <= med <= 4000.0:
        looks = "milli-g (divide by 1000)"
    else:
        looks = "neither g nor m/s^2"
    raise FatalError(f"{where} columns {_cols(heads, 'accel')}: the median |accel| is "
                     f"{med:.4g}, where a recording in g has about 1; it looks like {looks}")


def _check_mag(mag: np.ndarray, heads, where: str) -> bool:
    """True when the columns are all zero (a recording without a magnetometer)."""
    norms = np.linalg.norm(mag, axis=1)
    if not np.any(norms):
        return True
    med = float(np.median(norms))
    if 5.0 <= med <= 400.0:
        return False
    if 0.1 <= med < 5.0:
        looks = "gauss (multiply by 100 to get uT)"
    elif 0.005 <= med < 0.1:
        looks = "millitesla (multiply by 1000)"
    elif 400.0 < med < 5000.0:
        looks = "milligauss (divide by 10)"
    elif 5000.0 <= med < 5e6:
        looks = "nanotesla (divide by 1000)"
    elif med < 1e-3:
        looks = "tesla (multiply by 1e6)"
    else:
        looks = "no unit of magnetic field"
    raise FatalError(f"{where} columns {_cols(heads, 'mag')}: the median |field| is "
                     f"{med:.4g}, where the geomagnetic field is 25 to 65 uT; it looks like "
                     f"{looks}")


def _window(t: np.ndarray, seconds: float = 0.2) -> int:
    return max(1, int(round(seconds / float(np.median(np.diff(t))))))


def _rotation_ratio(moved_deg: np.ndarray, gyro_deg: np.ndarray, min_deg: float = 5.0):
    """Median of gyro angle / observed angle over windows that clearly moved, or None."""
    ok = moved_deg > min_deg
    if np.count_nonzero(ok) < 5:
        return None
    return float(np.median(gyro_deg[ok] / moved_deg[ok]))


def _gyro_angle_deg(gyro: np.ndarray, t: np.ndarray, w: int) -> np.ndarray:
    """|sum of gyro dt| over windows of w rows: the rotation angle, to first order."""
    dt = np.diff(t, prepend=t[0])
    c = np.cumsum(gyro * dt[:, None], axis=0)
    return np.linalg.norm(c[w:] - c[:-w], axis=1)


def _check_gyro(gyro, accel, t, heads, where: str) -> None:
    peak = float(np.max(np.abs(gyro)))
    if peak > 20000.0:
        raise FatalError(f"{where} columns {_cols(heads, 'gyro')}: peaks of {peak:.4g}, ten "
                         f"times the MPU-9250's largest range (2000 deg/s); it looks like "
                         f"millidegrees/s or another unit; give deg/s")
    # The direction of gravity turns by no more than the board does (a lower bound on the
    # rotation), in windows where the accelerometer reads about 1 g at both ends.
    w = _window(t)
    if len(t) <= w:
        return
    a = accel / np.maximum(np.linalg.norm(accel, axis=1, keepdims=True), 1e-12)
    n = np.linalg.norm(accel, axis=1)
    calm = (np.abs(n[:-w] - 1.0) < 0.1) & (np.abs(n[w:] - 1.0) < 0.1)
    tilt = np.degrees(np.arccos(np.clip(np.sum(a[:-w] * a[w:], axis=1), -1.0, 1.0)))
    ratio = _rotation_ratio(np.where(calm, tilt, 0.0), _gyro_angle_deg(gyro, t, w))
    if ratio is not None and ratio < 0.1:
        raise FatalError(f"{where} columns {_cols(heads, 'gyro')}: the gyro accounts for "
                         f"{ratio:.3f} of the tilt changes the accelerometer shows; 0.0175 "
                         f"is what rad/s read as deg/s gives. It looks like rad/s: multiply "
                         f"by 57.29578")


def _check_truth_angles(truth, gyro, t, heads, where: str) -> None:
    w = _window(t)
    if len(t) <= w:
        return
    moved = np.degrees((truth[:-w].inv() * truth[w:]).magnitude())
    ratio = _rotation_ratio(_gyro_angle_deg(gyro, t, w), moved)
    if ratio is not None and ratio < 0.1:
        raise FatalError(f"{where} columns '{heads['yaw_deg'].text}', "
                         f"'{heads['pitch_deg'].text}', '{heads['roll_deg'].text}': the truth "
                         f"turns {ratio:.3f} times as far as the gyro; they look like radians: "
                         f"multiply by 57.29578")


# --- raw capture --------------------------------------------------------------------------


def load_capture(path: Path, data: bytes, gyro_fs: int | None = None,
                 accel_fs: int | None = None) -> Recording:
    msgs, stats = protocol.read_all(data)
    raw = [m for m in msgs if m.name == "RAW"]
    where = str(path)
    if not raw:
        raise FatalError(f"{where}: a capture with no RAW frame ({stats.frames} frames; was "
                         f"`raw on`?); nothing to replay")
    configs = [m for m in msgs if m.name == "CONFIG"]
    notes = []
    if stats.damaged or stats.seq_gaps:
        notes.append(f"capture: {stats.damaged} damaged frames skipped, {stats.seq_gaps} lost "
                     f"by seq; their samples are missing from the replay too")
    keys = ("gyro_fs", "accel_fs", "rate_hz", "asa", "ak_cntl1")
    if configs:
        first = configs[0]
        for c in configs[1:]:
            diff = [k for k in keys if c.values[k] != first.values[k]]
            if diff:
                raise FatalError(f"{where}: CONFIG frame seq {c.seq} (t_us {c.t_us}) changes "
                                 f"{', '.join(diff)} from seq {first.seq}; replay one "
                                 f"configuration at a time")
        cfg = first.values
        if gyro_fs is not None and gyro_fs != cfg["gyro_fs"] or \
                accel_fs is not None and accel_fs != cfg["accel_fs"]:
            notes.append("the ranges given differ from the capture's CONFIG; the capture's "
                         "counts are converted at the capture's ranges")
        gyro_fs, accel_fs = cfg["gyro_fs"], cfg["accel_fs"]
        rate_hz, asa = int(cfg["rate_hz"]), tuple(int(a) for a in cfg["asa"])
        mag_bits = 16 if cfg["ak_cntl1"] & 0x10 or not cfg["ak_cntl1"] else 14
    else:
        if gyro_fs is None or accel_fs is None:
            raise FatalError(f"{where}: the capture has no CONFIG frame, so the ranges its "
                             f"counts were taken at are unknown; give --gyro-range and "
                             f"--accel-range")
        rate_hz, asa, mag_bits = None, (128, 128, 128), 16
        notes.append("capture without CONFIG: ASA taken as 128 (no adjustment)")
    t_us = unwrap_u32(np.array([m.t_us for m in raw], dtype=np.int64))
    back = np.flatnonzero(np.diff(t_us) <= 0)
    if len(back):
        i = int(back[0]) + 1
        raise FatalError(f"{where}: RAW frame seq {raw[i].seq} has t_us {raw[i].t_us}, not "
                         f"after the previous RAW frame's {raw[i - 1].t_us} (the board reset?); "
                         f"replay one boot at a time")
    col = lambda key: np.array([m.values[key] for m in raw], dtype=np.int64)  # noqa: E731
    accel_c, gyro_c, mag_h = col("accel"), col("gyro"), col("mag")
    temp, mag_flags = col("temp"), col("mag_flags")
    rows = counts_to_rows((t_us - t_us[0]) * 1e-6, accel_c, gyro_c, mag_h, temp, gyro_fs,
                          accel_fs, asa, mag_bits, absent=(mag_flags & protocol.MAG_ABSENT) != 0)
    first_raw = msgs.index(raw[0])
    from_boot = bool(configs) and msgs.index(configs[0]) < first_raw and t_us[0] < 2_000_000
    att = [m for m in msgs if m.name == "ATTITUDE"]
    return Recording(
        path=path, kind="capture", frame=None, rows=rows, t0_s=float(t_us[0]) * 1e-6,
        notes=notes, rate_hz=rate_hz, gyro_fs=gyro_fs, accel_fs=accel_fs, asa=asa,
        mag_bits=mag_bits, from_boot=from_boot,
        raw={"t_us": t_us, "seq": np.array([m.seq for m in raw], dtype=np.int64),
             "accel": accel_c, "gyro": gyro_c, "mag": mag_h, "temp": temp,
             "mag_flags": mag_flags},
        attitude={"t_us": unwrap_u32(np.array([m.t_us for m in att], dtype=np.int64)),
                  "q_q30": np.array([m.q_q30 for m in att], dtype=np.int64).reshape(-1, 4),
                  "flags": np.array([m.flags for m in att], dtype=np.int64)})


def unwrap_u32(t) -> np.ndarray:
    """Undo the wraps of the board's u32 t_us (every 71.6 min) in a time-ordered series (as
    checks.unwrap_u32, which sits a layer above this one)."""
    t = np.asarray(t, dtype=np.int64)
    wraps = np.concatenate([[0], np.cumsum(np.diff(t) < -(1 << 31))]) if len(t) else t
    return t + wraps * (1 << 32)


def counts_to_rows(t_s, accel, gyro, mag_h, temp, gyro_fs: int, accel_fs: int, asa,
                   mag_bits: int = 16, absent=None) -> np.ndarray:
    """Register counts -> FXIN rows (chip axes) whose quantisation gives the counts back.

    Each count becomes the centre of its step, count / (LSB per unit): the chips round half
    away from zero (counts.round_half_away), so a value half a step from either edge cannot
    round to a neighbour, whatever the float error of the division. A saturated count comes
    back as the rail, which saturates again. Mag: HX..HZ (die axes, before ASA) ->
    H * 0.15 uT * (1 + (ASA - 128) / 256) in die axes -> chip axes. Checked on the way out."""
    accel = np.asarray(accel, dtype=np.int64)
    gyro = np.asarray(gyro, dtype=np.int64)
    mag_h = np.asarray(mag_h, dtype=np.int64)
    temp = np.asarray(temp, dtype=np.int64)
    b_ak = mag_h * (counts.AK8963_UT_PER_LSB[mag_bits] * counts.asa_adjustment(asa))
    if absent is not None:
        b_ak = np.where(np.asarray(absent)[:, None], 0.0, b_ak)
    rows = np.column_stack([
        np.asarray(t_s, dtype=float),
        gyro / counts.GYRO_LSB_PER_DPS[gyro_fs],
        accel / counts.ACCEL_LSB_PER_G[accel_fs],
        ak_to_chip(b_ak),
        temp / counts.TEMP_LSB_PER_C + counts.TEMP_ROOM_OFFSET_C,
    ])
    back = counts.mpu_counts(rows, gyro_fs, accel_fs)
    h_back, _ = counts.ak_counts(rows[:, counts.COL_MAG], asa, mag_bits)
    present = np.ones(len(rows), bool) if absent is None else ~np.asarray(absent)
    if (np.any(back[:, 0:3] != accel) or np.any(back[:, 4:7] != gyro)
            or np.any(back[:, 3] != temp) or np.any(h_back[present] != mag_h[present])):
        raise FatalError("internal: counts do not survive the round trip to physical units")
    return rows
