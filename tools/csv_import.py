"""Measured accelerometer CSV -> the plant's CAN frames: validate, resample, quantise.

Input is the format `shockbench simulate --csv` writes: a header line
``time_s,speed_kph,body_<c>,wheel_<c>,...`` for any subset of the corners fl fr rl rr
(both columns of a corner), readings in m/s^2 as the accelerometers report them (specific
force, +9.81 at rest), any constant sample rate >= 100 Hz. Optional ``ride_<c>`` columns
(corners with accelerometer columns only) carry a ride-height sensor's suspension travel
in mm, + = compressed from the design ride height (as RIDE_HEIGHT, docs/can.md).

- Validation (`CsvError`, one line naming the line and column): unknown, duplicate or
  missing columns, text / NaN / infinity in a number, time not strictly increasing, sample
  times off the uniform grid by more than `JITTER_TOLERANCE` of a period (a dropped sample, a
  pause), a rate below `MIN_RATE_HZ`.
- Resampling to the bus rate (`dbc.accel_sample_rate_hz()`, 200 Hz) with
  `scipy.signal.resample_poly` and a Kaiser-window FIR designed here (`anti_alias_fir`):
  pass band up to `PASS_FRACTION` of the lower Nyquist frequency, >= `STOP_ATTENUATION_DB`
  attenuation from that Nyquist frequency on, linear phase (output sample k is at
  t0 + k / 200 s, no delay). At exactly 200 Hz the samples pass unfiltered.
  Speed is interpolated linearly (a filter would ring on speed steps).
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

from dbc import ACCEL_LSB_MPS2, accel_sample_rate_hz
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


class CsvError(ValueError):
    """Bad input CSV; the message names the line and column."""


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


def _header(path: Path, first: str) -> list[str]:
    names = [n.strip() for n in first.rstrip("\r\n").split(",")]
    allowed = set(expected_columns(CSV_CORNERS, CSV_CORNERS))
    seen: set[str] = set()
    for k, name in enumerate(names, 1):
        if name not in allowed:
            raise CsvError(f"{path}: line 1, column {k}: unknown column {name!r} (expected "
                           f"time_s, speed_kph, body_<c>, wheel_<c> and optionally ride_<c> "
                           f"for c in fl fr rl rr)")
        if name in seen:
            raise CsvError(f"{path}: line 1, column {k}: column {name!r} appears twice")
        seen.add(name)
    for name in ("time_s", "speed_kph"):
        if name not in seen:
            raise CsvError(f"{path}: line 1: missing column {name!r}")
    corners = tuple(c for c in CSV_CORNERS if f"body_{c}" in seen or f"wheel_{c}" in seen)
    if not corners:
        raise CsvError(f"{path}: line 1: no accelerometer column (body_<c>, wheel_<c>)")
    for c in corners:
        for name in (f"body_{c}", f"wheel_{c}"):
            if name not in seen:
                raise CsvError(f"{path}: line 1: missing column {name!r} (corner {c} needs "
                               f"body_{c} and wheel_{c})")
    for c in CSV_CORNERS:
        if f"ride_{c}" in seen and c not in corners:
            raise CsvError(f"{path}: line 1: column 'ride_{c}' without body_{c} and wheel_{c}")
    return names


def _row_lines(path: Path) -> list[int]:
    """File line number of each data row (numpy's loadtxt skips blank lines)."""
    out = []
    with path.open(encoding="utf-8", errors="replace") as f:
        next(f, None)
        for lineno, line in enumerate(f, 2):
            if line.strip():
                out.append(lineno)
    return out


def _locate_parse_error(path: Path, names: list[str]) -> CsvError:
    """The first cell numpy could not read, found by a plain line-by-line scan."""
    with path.open(encoding="utf-8", errors="replace", newline="") as f:
        rows = csv.reader(f)
        next(rows, None)
        for lineno, row in enumerate(rows, 2):
            if not row or not "".join(row).strip():
                continue
            if len(row) != len(names):
                return CsvError(f"{path}: line {lineno}: {len(row)} fields, the header has "
                                f"{len(names)}")
            for k, cell in enumerate(row):
                try:
                    value = float(cell)
                except ValueError:
                    return CsvError(f"{path}: line {lineno}, column {names[k]}: {cell.strip()!r} "
                                    f"is not a number")
                if not math.isfinite(value):
                    return CsvError(f"{path}: line {lineno}, column {names[k]}: {cell.strip()} "
                                    f"is not a finite number")
    return CsvError(f"{path}: cannot be read as CSV")


def read_measured_csv(path: str | PathLike[str]) -> MeasuredData:
    """Read and validate a measured CSV (see the module docstring); CsvError if bad."""
    path = Path(path)
    try:
        with path.open(encoding="utf-8", errors="replace") as f:
            first = f.readline()
    except OSError as err:
        raise CsvError(f"{path}: {err.strerror or err}") from None
    if not first.strip():
        raise CsvError(f"{path}: line 1: empty file, expected a header line")
    names = _header(path, first)
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64, ndmin=2,
                          comments=None, encoding="utf-8")
    except ValueError:
        raise _locate_parse_error(path, names) from None
    if data.shape[0] < 2:
        raise CsvError(f"{path}: {data.shape[0]} data rows, need at least 2")
    if data.shape[1] != len(names):
        raise _locate_parse_error(path, names)
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column {names[col]}: {data[row, col]} is not a "
                       f"finite number")
    cols = {n: data[:, k] for k, n in enumerate(names)}
    t = cols["time_s"]
    dt = np.diff(t)
    if (dt <= 0).any():
        row = int(np.argmax(dt <= 0)) + 1
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column time_s: time {t[row]:g} s does not "
                       f"increase (previous {t[row - 1]:g} s)")
    period_s = (t[-1] - t[0]) / (len(t) - 1)
    off = np.abs(t - (t[0] + period_s * np.arange(len(t))))
    if (off > JITTER_TOLERANCE * period_s).any():
        row = int(np.argmax(off > JITTER_TOLERANCE * period_s))
        line = _row_lines(path)[row]
        raise CsvError(f"{path}: line {line}, column time_s: uneven sampling, time {t[row]:g} s "
                       f"is {off[row] * 1e3:.3g} ms off the {1.0 / period_s:.6g} Hz grid "
                       f"(tolerance {JITTER_TOLERANCE:g} of a period)")
    rate_hz = 1.0 / period_s
    if rate_hz < MIN_RATE_HZ * (1 - 1e-9):
        raise CsvError(f"{path}: lines 2-{_row_lines(path)[-1]}, column time_s: sample rate "
                       f"{rate_hz:.6g} Hz is below {MIN_RATE_HZ:g} Hz")
    corners = tuple(c for c in CSV_CORNERS if f"body_{c}" in cols)
    return MeasuredData(str(path), t, cols["speed_kph"], corners,
                        {c: cols[f"body_{c}"] for c in corners},
                        {c: cols[f"wheel_{c}"] for c in corners}, rate_hz,
                        {c: cols[f"ride_{c}"] for c in corners if f"ride_{c}" in cols})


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


def to_bus_samples(data: MeasuredData, bus_rate_hz: int | None = None) -> BusSamples:
    """Resample to the bus rate and quantise to raw counts (see the module docstring)."""
    bus_rate_hz = bus_rate_hz or accel_sample_rate_hz()
    up, down = resample_ratio(data.rate_hz, bus_rate_hz)
    t0 = float(data.time_s[0])
    n_in = len(data.time_s)
    n_out = (n_in * up) // down + bool((n_in * up) % down) if up != down else n_in
    duration_s = float(data.time_s[-1] - t0)
    n_out = min(n_out, int(math.floor(duration_s * bus_rate_hz + 1e-6)) + 1)
    time_s = t0 + np.arange(n_out) / bus_rate_hz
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
    speed = np.interp(time_s, data.time_s, data.speed_kph)
    over = int(np.count_nonzero((speed < 0) | (speed > SPEED_MAX_KPH)))
    if over:
        clipped["speed_kph"] = over
    speed = np.clip(speed, 0.0, SPEED_MAX_KPH)
    ride = {}
    for c, mm in data.ride_mm.items():
        raw = np.rint(np.interp(time_s, data.time_s, mm) / RIDE_LSB_MM)
        over = int(np.count_nonzero((raw > RIDE_MAX) | (raw < RIDE_MIN)))
        if over:
            clipped[f"ride_{c}"] = over
        ride[c] = np.clip(raw, RIDE_MIN, RIDE_MAX).astype(np.int16)
    return BusSamples(time_s, speed, data.corners, body, wheel, data.rate_hz, clipped, ride)


def write_candump(samples: BusSamples, path: str | PathLike[str], channel: str = "can0") -> int:
    """The plant's frames for `samples` (E2E counters and CRC by plant.frames), then ignition
    off as the plant sends at the end of a drive, through python-can's writer for the
    suffix. Returns the number of frames written."""
    count = 0
    logger: Any = can.Logger(Path(path))
    try:
        last = 0.0
        for msg in iter_frames(samples):
            msg.channel = channel
            logger.on_message_received(msg)
            last = msg.timestamp
            count += 1
        off = ignition_off_frame(len(samples.time_s))
        off.timestamp = max(last, float(samples.time_s[0]) + off.timestamp)
        off.channel = channel
        logger.on_message_received(off)
        count += 1
    finally:
        logger.stop()
    return count
