"""Measured accelerometer CSV -> the plant's CAN frames: validate, resample, quantise.

Input is the format `shockbench simulate --csv` writes: a header line
``time_s,speed_kph,body_<c>,wheel_<c>,...`` for any subset of the corners fl fr rl rr
(both columns of a corner), readings in m/s^2 as the accelerometers report them (specific
force, +9.81 at rest), any constant sample rate >= 100 Hz. Optional ``ride_<c>`` columns
(corners with accelerometer columns only) carry a ride-height sensor's suspension travel
in mm, + = compressed from the design ride height (as RIDE_HEIGHT, docs/can.md).

A measurement file in another layout is read through a `CsvLayout`: its own column names
(`columns`, canonical name -> the file's header name, a leading ``-`` negating the column),
delimiter, decimal comma and units (g, m/s or mph, ms); the file's other columns are then
ignored (and listed). The ECU expects specific force, +9.81 at rest: an accelerometer
column whose median reads below -`FLIPPED_AXIS_G` g (an axis pointing down: negate it) or
within +-`FLIPPED_AXIS_G` g of 0 (gravity removed: `add_gravity`) is refused.

- Validation (`CsvError`, one line naming the line and column): unknown, duplicate or
  missing columns, text / NaN / infinity in a number, time not strictly increasing, sample
  times off the uniform grid by more than `JITTER_TOLERANCE` of a period (a dropped sample, a
  pause), a rate below `MIN_RATE_HZ`.
- Resampling to the bus rate (`dbc.accel_sample_rate_hz()`, 200 Hz) with
  `scipy.signal.resample_poly` and a Kaiser-window FIR designed here (`anti_alias_fir`):
  pass band up to `PASS_FRACTION` of the lower Nyquist frequency, >= `STOP_ATTENUATION_DB`
  attenuation from that Nyquist frequency on, linear phase (output sample k is at
  t0 + k / 200 s, no delay). At exactly 200 Hz the samples pass unfiltered.
  Speed is interpolated linearly (a filter would ring on speed steps), at the input time
  each tick stands for (`source_time_s`).
- Quantisation: round to the nearest count of 1/2048 g; values beyond the sensor's int16
  range (+-16 g) are CLIPPED and COUNTED (as the real sensor saturates), per column, never
  refused. Speeds outside the VEHICLE_SPEED field (0..511.99 km/h) are clipped and counted.
  Ride heights are interpolated linearly (like the speed) and rounded to 0.05 mm; values
  beyond the 12-bit field clip to its limits (which the ECU reads as a saturated sensor)
  and are counted.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from fractions import Fraction
from os import PathLike
from pathlib import Path
from typing import Any

import can
import numpy as np
from scipy import signal

from dbc import (
    ACCEL_LSB_MPS2,
    STANDARD_GRAVITY_MPS2,
    accel_message_name,
    accel_sample_rate_hz,
    codec,
)
from plant.frames import ignition_off_frame, iter_frames
from plant.ride_height import RAW_MAX as RIDE_MAX
from plant.ride_height import RAW_MIN as RIDE_MIN
from plant.ride_height import RIDE_LSB_MM

CSV_CORNERS = ("fl", "fr", "rl", "rr")
MIN_RATE_HZ = 100.0
JITTER_TOLERANCE = 0.25  # of one sample period, against the uniform grid of the file's rate
PASS_FRACTION = 0.8  # pass band edge, fraction of the lower Nyquist frequency
STOP_ATTENUATION_DB = 80.0
INT16_MIN, INT16_MAX = -32768, 32767
SPEED_MAX_KPH = 0xFFFF / 128.0
MAX_RATIO_DENOMINATOR = 1000


FLIPPED_AXIS_G = 0.5
ACCEL_UNITS_MPS2 = {"mps2": 1.0, "g": STANDARD_GRAVITY_MPS2}
SPEED_UNITS_KPH = {"kph": 1.0, "mps": 3.6, "mph": 1.609344}
TIME_UNITS_S = {"s": 1.0, "ms": 1e-3}


class CsvError(ValueError):
    """Bad input CSV; the message names the line and column."""


@dataclass(frozen=True)
class CsvLayout:
    """How a measurement file differs from the format of `shockbench simulate --csv`."""

    columns: dict[str, str] = field(default_factory=dict)
    """Canonical column (time_s, speed_kph, body_<c>, wheel_<c>, ride_<c>) -> the file's
    header name; a leading '-' negates the column (unless the header has that name)."""
    delimiter: str = ","
    decimal_comma: bool = False
    accel_unit: str = "mps2"
    speed_unit: str = "kph"
    time_unit: str = "s"
    add_gravity: bool = False
    """The file's accelerations have gravity removed (0 at rest): add +1 g back."""

    def __post_init__(self) -> None:
        allowed = set(expected_columns(CSV_CORNERS, CSV_CORNERS))
        unknown = sorted(set(self.columns) - allowed)
        if unknown:
            raise CsvError(f"unknown column(s) {', '.join(unknown)} to map (expected time_s, "
                           "speed_kph, body_<c>, wheel_<c>, ride_<c> for c in fl fr rl rr)")
        if any(not v.lstrip("-").strip() for v in self.columns.values()):
            raise CsvError("a mapped column needs the file's header name")
        if len(self.delimiter) != 1 or self.delimiter in '."\r\n' or (
                self.decimal_comma and self.delimiter == ","):
            raise CsvError(f"delimiter {self.delimiter!r}: one character, not a quote, a point "
                           "or a line break, and not ',' with a decimal comma")
        for name, value, units in (("accel unit", self.accel_unit, ACCEL_UNITS_MPS2),
                                   ("speed unit", self.speed_unit, SPEED_UNITS_KPH),
                                   ("time unit", self.time_unit, TIME_UNITS_S)):
            if value not in units:
                raise CsvError(f"{name} {value!r}: expected one of {', '.join(units)}")

    @property
    def mapped(self) -> bool:
        """True if the file has its own column names (its other columns are ignored)."""
        return bool(self.columns)


@dataclass(frozen=True)
class _Column:
    name: str  # canonical
    index: int  # in the file's rows
    source: str  # the file's header name
    sign: float


@dataclass
class MeasuredData:
    """A validated CSV: time, speed and the accelerometer columns (m/s^2)."""

    path: str
    time_s: np.ndarray
    speed_kph: np.ndarray
    corners: tuple[str, ...]
    body_mps2: dict[str, np.ndarray]
    wheel_mps2: dict[str, np.ndarray]
    rate_hz: float
    ride_mm: dict[str, np.ndarray] = field(default_factory=dict)  # ride_<c> columns
    ignored_columns: tuple[str, ...] = ()  # the file's columns a CsvLayout left unmapped


@dataclass
class BusSamples:
    """What plant.frames.iter_frames needs: bus-rate time, speed and raw int16 counts."""

    time_s: np.ndarray
    speed_kph: np.ndarray
    corners: tuple[str, ...]
    body_raw: dict[str, np.ndarray]
    wheel_raw: dict[str, np.ndarray]
    input_rate_hz: float
    clipped: dict[str, int] = field(default_factory=dict)  # column -> samples clipped
    ride_raw: dict[str, np.ndarray] = field(default_factory=dict)  # RIDE_HEIGHT counts


def expected_columns(corners: tuple[str, ...], ride: tuple[str, ...] = ()) -> list[str]:
    cols = ["time_s", "speed_kph"]
    for c in corners:
        cols += [f"body_{c}", f"wheel_{c}"]
    return cols + [f"ride_{c}" for c in ride]


DEFAULT_LAYOUT = CsvLayout()


def _split_header(first: str, layout: CsvLayout) -> list[str]:
    row = next(csv.reader([first.rstrip("\r\n")], delimiter=layout.delimiter), [])
    return [n.strip() for n in row]


def _columns(path: Path, first: str, layout: CsvLayout) -> tuple[list[_Column], int, list[str]]:
    """The columns to read (canonical names, file positions, signs), the header's field
    count and the file's columns left unmapped; CsvError naming the problem."""
    names = _split_header(first, layout)
    allowed = set(expected_columns(CSV_CORNERS, CSV_CORNERS))
    cols: list[_Column] = []
    ignored: list[str] = []
    if not layout.mapped:
        seen: set[str] = set()
        for k, name in enumerate(names, 1):
            if name not in allowed:
                raise CsvError(f"{path}: line 1, column {k}: unknown column {name!r} (expected "
                               f"time_s, speed_kph, body_<c>, wheel_<c> and optionally ride_<c> "
                               f"for c in fl fr rl rr; a file with its own column names: "
                               f"--column NAME=HEADER)")
            if name in seen:
                raise CsvError(f"{path}: line 1, column {k}: column {name!r} appears twice")
            seen.add(name)
            cols.append(_Column(name, k - 1, name, 1.0))
    else:
        position: dict[str, int] = {}
        twice: set[str] = set()  # an error only if mapped: unused channels may repeat names
        for k, name in enumerate(names):
            if name in position:
                twice.add(name)
            position.setdefault(name, k)
        mapping = dict(layout.columns)
        for canon in sorted(allowed - set(mapping)):
            if canon in position:
                mapping[canon] = canon  # already named as the ECU's columns
        used: set[int] = set()
        for canon, source in mapping.items():
            sign = 1.0
            if source not in position and source.startswith("-"):
                source, sign = source[1:].strip(), -1.0
            if source not in position:
                raise CsvError(f"{path}: line 1: no column {source!r} (mapped to {canon}) in the "
                               f"header ({', '.join(repr(n) for n in names[:12])}"
                               f"{', ...' if len(names) > 12 else ''})")
            if source in twice:
                raise CsvError(f"{path}: line 1: column {source!r} (mapped to {canon}) appears "
                               "twice in the header")
            if position[source] in used:
                raise CsvError(f"{path}: line 1: column {source!r} is mapped twice")
            used.add(position[source])
            cols.append(_Column(canon, position[source], source, sign))
        cols.sort(key=lambda c: c.index)
        ignored = [n for k, n in enumerate(names) if k not in used]
    seen_canon = {c.name for c in cols}
    for name in ("time_s", "speed_kph"):
        if name not in seen_canon:
            raise CsvError(f"{path}: line 1: missing column {name!r}")
    corners = tuple(c for c in CSV_CORNERS
                    if f"body_{c}" in seen_canon or f"wheel_{c}" in seen_canon)
    if not corners:
        raise CsvError(f"{path}: line 1: no accelerometer column (body_<c>, wheel_<c>)")
    for c in corners:
        for name in (f"body_{c}", f"wheel_{c}"):
            if name not in seen_canon:
                raise CsvError(f"{path}: line 1: missing column {name!r} (corner {c} needs "
                               f"body_{c} and wheel_{c})")
    for c in CSV_CORNERS:
        if f"ride_{c}" in seen_canon and c not in corners:
            raise CsvError(f"{path}: line 1: column 'ride_{c}' without body_{c} and wheel_{c}")
    return cols, len(names), ignored


def _label(col: _Column) -> str:
    return col.name if col.source == col.name else f"{col.name} ({col.source!r})"


def _cell(text: str, layout: CsvLayout) -> float:
    return float(text.replace(",", ".") if layout.decimal_comma else text)


def _row_lines(path: Path) -> list[int]:
    """File line number of each data row (numpy's loadtxt skips blank lines)."""
    out = []
    with path.open(encoding="utf-8", errors="replace") as f:
        next(f, None)
        for lineno, line in enumerate(f, 2):
            if line.strip():
                out.append(lineno)
    return out


def _locate_parse_error(path: Path, cols: list[_Column], n_fields: int,
                        layout: CsvLayout) -> CsvError:
    """The first cell numpy could not read, found by a plain line-by-line scan."""
    with path.open(encoding="utf-8", errors="replace", newline="") as f:
        rows = csv.reader(f, delimiter=layout.delimiter)
        next(rows, None)
        for lineno, row in enumerate(rows, 2):
            if not row or not "".join(row).strip():
                continue
            if len(row) != n_fields:
                return CsvError(f"{path}: line {lineno}: {len(row)} fields, the header has "
                                f"{n_fields}")
            for col in cols:
                cell = row[col.index]
                try:
                    value = _cell(cell, layout)
                except ValueError:
                    return CsvError(f"{path}: line {lineno}, column {_label(col)}: "
                                    f"{cell.strip()!r} is not a number")
                if not math.isfinite(value):
                    return CsvError(f"{path}: line {lineno}, column {_label(col)}: "
                                    f"{cell.strip()} is not a finite number")
    return CsvError(f"{path}: cannot be read as CSV")


def read_measured_csv(path: str | PathLike[str],
                      layout: CsvLayout = DEFAULT_LAYOUT) -> MeasuredData:
    """Read and validate a measured CSV (see the module docstring); CsvError if bad."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8-sig", errors="replace") as f:  # a BOM (Excel) goes
            first = f.readline()
    except OSError as err:
        raise CsvError(f"{path}: {err.strerror or err}") from None
    if not first.strip():
        raise CsvError(f"{path}: line 1: empty file, expected a header line")
    cols, n_fields, ignored = _columns(path, first, layout)
    try:
        data = np.loadtxt(path, delimiter=layout.delimiter, skiprows=1, dtype=np.float64,
                          ndmin=2, comments=None, encoding="utf-8", quotechar='"',
                          usecols=[c.index for c in cols] if layout.mapped else None,
                          converters=(lambda text: _cell(text, layout))
                          if layout.decimal_comma else None)
    except ValueError:
        raise _locate_parse_error(path, cols, n_fields, layout) from None
    if data.shape[0] < 2:
        raise CsvError(f"{path}: {data.shape[0]} data rows, need at least 2")
    if data.shape[1] != len(cols):
        raise _locate_parse_error(path, cols, n_fields, layout)
    if layout.mapped and _field_counts_differ(path, n_fields, layout):
        raise _locate_parse_error(path, cols, n_fields, layout)
    bad = ~np.isfinite(data)
    if bad.any():
        row, k = np.argwhere(bad)[0]
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column {_label(cols[k])}: {data[row, k]} is not "
                       f"a finite number")
    scale = {"time_s": TIME_UNITS_S[layout.time_unit],
             "speed_kph": SPEED_UNITS_KPH[layout.speed_unit]}
    accel = ACCEL_UNITS_MPS2[layout.accel_unit]
    values = {c.name: data[:, k] * (c.sign * scale.get(c.name, 1.0 if c.name.startswith("ride_")
                                                        else accel))
              for k, c in enumerate(cols)}
    by_name = {c.name: c for c in cols}
    for name, v in values.items():
        if not name.startswith(("body_", "wheel_")):
            continue
        if layout.add_gravity:
            v += STANDARD_GRAVITY_MPS2
        problem = accel_level_problem(v, f"--column {name}=-{by_name[name].source}")
        if problem:
            raise CsvError(f"{path}: column {_label(by_name[name])}: {problem}")
    t = values["time_s"]
    time_label = _label(by_name["time_s"])
    dt = np.diff(t)
    if (dt <= 0).any():
        row = int(np.argmax(dt <= 0)) + 1
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column {time_label}: time {t[row]:g} s does not "
                       f"increase (previous {t[row - 1]:g} s)")
    period_s = (t[-1] - t[0]) / (len(t) - 1)
    off = np.abs(t - (t[0] + period_s * np.arange(len(t))))
    if (off > JITTER_TOLERANCE * period_s).any():
        row = int(np.argmax(off > JITTER_TOLERANCE * period_s))
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column {time_label}: uneven sampling, time "
                       f"{t[row]:g} s is {off[row] * 1e3:.3g} ms off the {1.0 / period_s:.6g} "
                       f"Hz grid (tolerance {JITTER_TOLERANCE:g} of a period)")
    rate_hz = 1.0 / period_s
    if rate_hz < MIN_RATE_HZ * (1 - 1e-9):
        raise CsvError(f"{path}: lines 2-{_row_lines(path)[-1]}, column {time_label}: sample "
                       f"rate {rate_hz:.6g} Hz is below {MIN_RATE_HZ:g} Hz")
    corners = tuple(c for c in CSV_CORNERS if f"body_{c}" in values)
    return MeasuredData(str(path), t, values["speed_kph"], corners,
                        {c: values[f"body_{c}"] for c in corners},
                        {c: values[f"wheel_{c}"] for c in corners}, rate_hz,
                        {c: values[f"ride_{c}"] for c in corners if f"ride_{c}" in values},
                        tuple(ignored))


def accel_level_problem(values_mps2: np.ndarray, negate_hint: str) -> str | None:
    """Why an accelerometer channel is not specific force along an axis pointing up (its
    median below -FLIPPED_AXIS_G g: the axis points down, negate it with `negate_hint`; or
    within +-FLIPPED_AXIS_G g of 0: gravity removed), or None if it reads as expected."""
    median = float(np.median(values_mps2))
    if median < -FLIPPED_AXIS_G * STANDARD_GRAVITY_MPS2:
        return (f"median {median:.3g} m/s^2; an accelerometer at rest reads +9.81 (specific "
                f"force, axis up), so this axis points down: negate it ({negate_hint})")
    if median < FLIPPED_AXIS_G * STANDARD_GRAVITY_MPS2:
        return (f"median {median:.3g} m/s^2, about 0 at rest as if gravity had been removed; "
                f"the ECU expects specific force (+9.81 at rest) and would flag the sensor's "
                f"level: add it back with --add-gravity")
    return None


def _field_counts_differ(path: Path, n_fields: int, layout: CsvLayout) -> bool:
    """With usecols numpy reads rows of any length; a row with fewer or more fields than
    the header is still an error (a cut or merged line)."""
    with path.open(encoding="utf-8", errors="replace", newline="") as f:
        rows = csv.reader(f, delimiter=layout.delimiter)
        next(rows, None)
        return any(row and "".join(row).strip() and len(row) != n_fields for row in rows)


def resample_ratio(rate_hz: float, bus_rate_hz: int) -> tuple[int, int]:
    """(up, down) with bus_rate / rate ~= up / down (rational approximation)."""
    ratio = Fraction(bus_rate_hz / rate_hz).limit_denominator(MAX_RATIO_DENOMINATOR)
    return ratio.numerator, ratio.denominator


def anti_alias_fir(up: int, down: int, rate_hz: float, bus_rate_hz: int) -> np.ndarray:
    """Kaiser-window low-pass for resample_poly, at the up-sampled rate `rate_hz * up`:
    pass to PASS_FRACTION of the lower Nyquist frequency, STOP_ATTENUATION_DB from it on."""
    fs_up = rate_hz * up
    nyquist_low = min(rate_hz, float(bus_rate_hz)) / 2.0
    edge_pass, edge_stop = PASS_FRACTION * nyquist_low, nyquist_low
    width = (edge_stop - edge_pass) / (fs_up / 2.0)
    numtaps, beta = signal.kaiserord(STOP_ATTENUATION_DB, width)
    numtaps |= 1  # odd: symmetric, integer delay, so resample_poly centres it
    cutoff = (edge_pass + edge_stop) / 2.0
    return signal.firwin(numtaps, cutoff, window=("kaiser", beta), fs=fs_up)


def _quantise(values_mps2: np.ndarray, name: str, clipped: dict[str, int]) -> np.ndarray:
    counts = np.rint(values_mps2 / ACCEL_LSB_MPS2)
    over = int(np.count_nonzero((counts > INT16_MAX) | (counts < INT16_MIN)))
    if over:
        clipped[name] = over
    return np.clip(counts, INT16_MIN, INT16_MAX).astype(np.int16)


def source_time_s(t0_s: float, n_out: int, rate_hz: float, bus_rate_hz: int) -> np.ndarray:
    """The input time each resampled tick stands for: tick k is input sample k * down / up
    (resample_poly), which is k / bus_rate only when the rational ratio is exact (a
    logger's clock 80 ppm fast drifts 7 ms in 90 s otherwise)."""
    up, down = resample_ratio(rate_hz, bus_rate_hz)
    return t0_s + np.arange(n_out) * (down / (up * rate_hz))


def to_bus_samples(data: MeasuredData, bus_rate_hz: int | None = None) -> BusSamples:
    """Resample to the bus rate and quantise to raw counts (see the module docstring)."""
    bus_rate_hz = bus_rate_hz or accel_sample_rate_hz()
    up, down = resample_ratio(data.rate_hz, bus_rate_hz)
    t0 = float(data.time_s[0])
    n_in = len(data.time_s)
    n_out = ((n_in - 1) * up) // down + 1  # the ticks that stand for an input instant inside
    # the file's span (tick k: input sample k * down / up); every sample at 200 Hz
    time_s = t0 + np.arange(n_out) / bus_rate_hz
    source_s = source_time_s(t0, n_out, data.rate_hz, bus_rate_hz)
    fir = anti_alias_fir(up, down, data.rate_hz, bus_rate_hz) if up != down else None

    def resample(x: np.ndarray) -> np.ndarray:
        if fir is None:
            return x[:n_out]
        return signal.resample_poly(x, up, down, window=fir, padtype="line")[:n_out]

    clipped: dict[str, int] = {}
    body = {c: _quantise(resample(data.body_mps2[c]), f"body_{c}", clipped)
            for c in data.corners}
    wheel = {c: _quantise(resample(data.wheel_mps2[c]), f"wheel_{c}", clipped)
             for c in data.corners}
    speed = np.interp(source_s, data.time_s, data.speed_kph)
    over = int(np.count_nonzero((speed < 0) | (speed > SPEED_MAX_KPH)))
    if over:
        clipped["speed_kph"] = over
    speed = np.clip(speed, 0.0, SPEED_MAX_KPH)
    ride = {}
    for c, mm in data.ride_mm.items():
        raw = np.rint(np.interp(source_s, data.time_s, mm) / RIDE_LSB_MM)
        over = int(np.count_nonzero((raw > RIDE_MAX) | (raw < RIDE_MIN)))
        if over:
            clipped[f"ride_{c}"] = over
        ride[c] = np.clip(raw, RIDE_MIN, RIDE_MAX).astype(np.int16)
    return BusSamples(time_s, speed, data.corners, body, wheel, data.rate_hz, clipped, ride)


def fewer_corners_hint(corners: tuple[str, ...]) -> str:
    """The import commands' closing advice for a file of fewer than four corners ("" for
    four)."""
    if len(corners) >= 4:
        return ""
    return (f"; fewer than four corners: if they come from a quarter-car rig or model, "
            f"replay with --corners {','.join(c.upper() for c in corners)}")


def write_candump(samples: BusSamples, path: str | PathLike[str], channel: str = "can0",
                  present: dict[str, np.ndarray] | None = None) -> int:
    """The plant's frames for `samples` (E2E counters and CRC by plant.frames), then ignition
    off as the plant sends at the end of a drive, through python-can's writer for the
    suffix. `present` (corner -> bool per tick) leaves out a corner's ACCEL frames at its
    False ticks, as if lost on the bus; every other frame is sent. Returns the frames
    written."""
    n = len(samples.time_s)
    keep: dict[int, list[bool]] = {}
    for c, flags in (present or {}).items():
        flags = np.asarray(flags, bool)
        if flags.shape != (n,):
            raise ValueError(f"present[{c!r}]: {flags.shape} flags for {n} ticks")
        keep[codec.message(accel_message_name(c.upper())).frame_id] = flags.tolist()
    seen = dict.fromkeys(keep, 0)  # ACCEL frames of each corner so far: its tick index
    count = 0
    logger: Any = can.Logger(Path(path))
    try:
        last = 0.0
        for msg in iter_frames(samples):
            if msg.arbitration_id in keep:
                tick = seen[msg.arbitration_id]
                seen[msg.arbitration_id] = tick + 1
                if not keep[msg.arbitration_id][tick]:
                    continue
            msg.channel = channel
            logger.on_message_received(msg)
            last = msg.timestamp
            count += 1
        off = ignition_off_frame(n)
        off.timestamp = max(last, float(samples.time_s[0]) + off.timestamp)
        off.channel = channel
        logger.on_message_received(off)
        count += 1
    finally:
        logger.stop()
    return count
