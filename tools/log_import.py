"""A CAN log under another car's DBC -> the plant's CAN frames: decode, grid, resample.

Measured accelerometers usually come as frames of the car's own CAN matrix. This reads such
a log (every format `tools.replay.logread` reads), decodes the mapped signals with cantools
under the user's DBC, and writes what `import-csv` writes: the plant's E2E-protected frames
at the bus rate, for `shockbench replay`.

- Mapping (`parse_signal_map`): canonical column -> ``[-]MESSAGE.SIGNAL`` of the DBC, for
  speed_kph (required), body_<c> and wheel_<c> (both, for each corner used) and ride_<c>. A
  leading ``-`` negates the signal (an axis pointing down). Units come from the DBC's
  signal units (g, m/s^2; km/h, m/s, mph; mm, cm, m) unless given; a signal without a known
  unit is refused until one is given.
- Timing: the accelerometer frames are sampled on one uniform grid, fitted to the first
  body signal's timestamps (rate and phase, so a logger clock's drift does not accumulate).
  Every frame goes to its nearest slot, after removing its message's mean phase against
  the grid (frames of one cycle sent at different moments are one sample). All
  accelerometer signals must share the grid's rate (within `RATE_TOLERANCE`), the rate
  must be >= `MIN_RATE_HZ`, and two frames in one slot are refused (jitter above half a
  period, or a message logged twice), as is a pause of more than `MAX_PAUSE_S` (two drives
  in one log: import each on its own). A message with an alive counter (`parse_counters`,
  ``--counter MESSAGE.SIGNAL``) takes its slots from the counter instead: each frame's step
  is the counter's increment (plus the whole turns a longer pause holds), so timestamps
  that jitter by several periods (a host's receive time) place it exactly; a repeated
  counter is refused.
- Missing frames are NOT filled in: a slot where a corner's body or wheel signal has no
  sample (a frame lost, undecodable or on another channel) leaves out that corner's ACCEL
  frame at every bus tick whose anti-alias filter reaches the slot, so the ECU sees lost
  frames there (counters and ticks run on), exactly as on a bus that drops frames; the
  other frames are sent. The gap is bridged linearly inside the filter only so that it
  stays stable; no bridged value reaches the log.
- Then as `import-csv`: the accelerometers' level check, resampling to the bus rate with
  the same anti-alias FIR, quantisation with clipping counted; speed and ride height are
  interpolated linearly from their own frames (held at the ends; ticks further than
  `SPEED_HOLD_S` from a speed frame are counted).
"""

from __future__ import annotations

import difflib
from collections import defaultdict
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from dbc import STANDARD_GRAVITY_MPS2, accel_sample_rate_hz
from tools.csv_import import (
    CSV_CORNERS,
    MIN_RATE_HZ,
    BusSamples,
    MeasuredData,
    accel_level_problem,
    anti_alias_fir,
    resample_ratio,
    source_time_s,
    to_bus_samples,
)
from tools.replay.logread import LogReadError, ReadStats, read_log

RATE_TOLERANCE = 0.01  # relative: every accelerometer signal's rate against the grid's
SPEED_HOLD_S = 0.5  # a tick further than this from every speed frame is counted as held
MAX_PAUSE_S = 60.0  # a longer pause in an accelerometer signal is refused (two drives)

ACCEL_UNITS_MPS2 = {"g": STANDARD_GRAVITY_MPS2, "mps2": 1.0}
SPEED_UNITS_KPH = {"kph": 1.0, "mps": 3.6, "mph": 1.609344}
RIDE_UNITS_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
# DBC unit strings -> the unit names above (compared lower-case, spaces removed)
DBC_UNITS = {
    "g": "g", "m/s^2": "mps2", "m/s2": "mps2", "m/s\u00b2": "mps2", "m/s/s": "mps2",
    "m/(s^2)": "mps2", "mps2": "mps2",
    "km/h": "kph", "kph": "kph", "kmh": "kph", "m/s": "mps", "mph": "mph",
    "mm": "mm", "cm": "cm", "m": "m",
}


class LogImportError(ValueError):
    """The log, the DBC or the mapping cannot give the ECU's inputs (one line: what and
    where)."""


@dataclass(frozen=True)
class SignalSource:
    """Where one canonical column comes from."""

    column: str  # speed_kph, body_<c>, wheel_<c>, ride_<c>
    message: str
    signal: str
    sign: float

    @property
    def spec(self) -> str:
        return f"{'-' if self.sign < 0 else ''}{self.message}.{self.signal}"

    @property
    def kind(self) -> str:
        return "speed" if self.column == "speed_kph" else self.column.split("_")[0]


def allowed_columns() -> list[str]:
    return ["speed_kph"] + [f"{k}_{c}" for c in CSV_CORNERS for k in ("body", "wheel", "ride")]


def parse_signal_map(items: list[str]) -> dict[str, SignalSource]:
    """``NAME=[-]MESSAGE.SIGNAL`` items -> sources; LogImportError naming a bad item."""
    sources: dict[str, SignalSource] = {}
    allowed = allowed_columns()
    for item in items:
        name, sep, spec = (part.strip() for part in item.partition("="))
        if not sep or not name or not spec:
            raise LogImportError(f"--signal {item!r}: expected NAME=[-]MESSAGE.SIGNAL")
        if name not in allowed:
            raise LogImportError(f"--signal {item!r}: unknown name {name!r} (expected "
                                 f"speed_kph, body_<c>, wheel_<c> or ride_<c>, c in fl fr rl rr)")
        if name in sources:
            raise LogImportError(f"--signal {name}: given twice")
        sign = -1.0 if spec.startswith("-") else 1.0
        message, dot, signal_name = spec.lstrip("-").strip().partition(".")
        if not dot or not message or not signal_name:
            raise LogImportError(f"--signal {item!r}: expected NAME=[-]MESSAGE.SIGNAL")
        sources[name] = SignalSource(name, message, signal_name, sign)
    if "speed_kph" not in sources:
        raise LogImportError("--signal speed_kph=MESSAGE.SIGNAL is required (the vehicle "
                             "speed)")
    corners = [c for c in CSV_CORNERS if f"body_{c}" in sources or f"wheel_{c}" in sources]
    if not corners:
        raise LogImportError("no accelerometer mapped: give --signal body_<c>=... and "
                             "wheel_<c>=... for at least one corner")
    for c in corners:
        for kind in ("body", "wheel"):
            if f"{kind}_{c}" not in sources:
                raise LogImportError(f"corner {c}: --signal {kind}_{c}=MESSAGE.SIGNAL is "
                                     f"missing (each corner needs body and wheel)")
    for c in CSV_CORNERS:
        if f"ride_{c}" in sources and c not in corners:
            raise LogImportError(f"--signal ride_{c}: corner {c} has no accelerometers mapped")
    return sources


def _db_signal(db: Any, source: SignalSource, option: str | None = None) -> tuple[Any, Any]:
    """The DBC's message and signal for `source`; LogImportError (naming `option`, default
    its --signal) if the DBC lacks either, with the nearest names."""
    option = option or f"--signal {source.column}"
    try:
        message = db.get_message_by_name(source.message)
    except KeyError:
        close = difflib.get_close_matches(source.message, [m.name for m in db.messages], 3)
        raise LogImportError(f"{option}: the DBC has no message "
                             f"{source.message!r}" + (f" (did you mean {', '.join(close)}?)"
                                                      if close else "")) from None
    names = [s.name for s in message.signals]
    if source.signal not in names:
        close = difflib.get_close_matches(source.signal, names, 3)
        raise LogImportError(f"{option}: message {source.message} has no "
                             f"signal {source.signal!r}" + (f" (did you mean {', '.join(close)}?)"
                                                            if close else ""))
    return message, message.get_signal_by_name(source.signal)


def unit_factor(source: SignalSource, dbc_unit: str | None, given: str | None) -> float:
    """Factor from the signal's unit to the column's canonical one (m/s^2, km/h, mm)."""
    table = {"body": ACCEL_UNITS_MPS2, "wheel": ACCEL_UNITS_MPS2, "speed": SPEED_UNITS_KPH,
             "ride": RIDE_UNITS_MM}[source.kind]
    option = {"body": "--accel-unit", "wheel": "--accel-unit", "speed": "--speed-unit",
              "ride": "--ride-unit"}[source.kind]
    if given is not None:
        if given not in table:
            raise LogImportError(f"{option} {given!r}: expected one of {', '.join(table)}")
        return table[given]
    unit = DBC_UNITS.get((dbc_unit or "").replace(" ", "").lower())
    if unit not in table:
        said = f"unit {dbc_unit!r}" if dbc_unit else "no unit"
        raise LogImportError(f"--signal {source.column}={source.spec}: the DBC gives {said}; "
                             f"name it with {option} ({', '.join(table)})")
    return table[unit]


@dataclass
class DecodeStats:
    """What decoding the log found, per mapped message, beyond the samples."""

    read: ReadStats
    frames: dict[str, int] = field(default_factory=dict)  # mapped message -> frames decoded
    undecodable: dict[str, int] = field(default_factory=dict)  # -> frames cantools refused
    first_undecodable: dict[str, str] = field(default_factory=dict)
    other_channel: int = 0  # frames of a mapped message on another channel
    other_frames: int = 0  # frames of ids that are not mapped


@dataclass(frozen=True)
class Counter:
    """An alive / sequence counter of an accelerometer message: its raw value counts the
    message's cycles modulo `modulus` (2 ** the signal's bits)."""

    message: str
    signal: str
    modulus: int
    scale: float
    offset: float


def parse_counters(items: list[str], db: Any, sources: dict[str, SignalSource]
                   ) -> dict[str, Counter]:
    """``MESSAGE.SIGNAL`` items -> message name -> Counter; LogImportError naming a bad item
    (a message that carries no mapped accelerometer signal, a signal it lacks)."""
    accel_messages = {s.message for s in sources.values() if s.kind in ("body", "wheel")}
    counters: dict[str, Counter] = {}
    for item in items:
        message_name, dot, signal_name = item.strip().partition(".")
        if not dot or not message_name or not signal_name:
            raise LogImportError(f"--counter {item!r}: expected MESSAGE.SIGNAL")
        if message_name not in accel_messages:
            raise LogImportError(f"--counter {item}: {message_name} carries no mapped "
                                 f"accelerometer signal ({', '.join(sorted(accel_messages))} "
                                 f"do)")
        if message_name in counters:
            raise LogImportError(f"--counter {message_name}: given twice")
        message, sig = _db_signal(db, SignalSource("counter", message_name, signal_name, 1.0),
                                  f"--counter {item}")
        counters[message_name] = Counter(message_name, signal_name, 2 ** int(sig.length),
                                         float(sig.scale), float(sig.offset))
    return counters


def read_signals(path: str | PathLike[str], db: Any, sources: dict[str, SignalSource],
                 units: dict[str, str | None], source_channel: str | None = None,
                 counters: dict[str, Counter] | None = None
                 ) -> tuple[dict[str, tuple[np.ndarray, np.ndarray]], dict[str, np.ndarray],
                            DecodeStats]:
    """Every sample of every mapped signal: column -> (time_s, value in canonical units),
    sorted by time; column -> the raw counter of each of its samples, for the columns
    whose message has one in `counters`. Frames cantools cannot decode are counted, not
    used."""
    counters = counters or {}
    by_key: dict[tuple[int, bool], Any] = {}
    wanted: dict[str, list[tuple[str, str, float]]] = defaultdict(list)
    for source in sources.values():
        message, sig = _db_signal(db, source)
        by_key[(message.frame_id, bool(message.is_extended_frame))] = message
        factor = unit_factor(source, sig.unit, units.get(source.kind))
        wanted[message.name].append((source.column, source.signal, source.sign * factor))
    stats = DecodeStats(ReadStats(str(path)))
    samples: dict[str, tuple[list[float], list[float]]] = {
        column: ([], []) for column in sources}
    counts: dict[str, list[int]] = {column: [] for column in sources
                                    if sources[column].message in counters}
    channels: dict[str, set[str]] = defaultdict(set)
    try:
        for msg in read_log(path, stats.read):
            if msg.is_error_frame or msg.is_remote_frame:
                continue
            message = by_key.get((msg.arbitration_id, bool(msg.is_extended_id)))
            if message is None:
                stats.other_frames += 1
                continue
            channel = str(msg.channel)
            if source_channel is not None and channel != source_channel:
                stats.other_channel += 1
                continue
            channels[message.name].add(channel)
            try:
                decoded = message.decode(bytes(msg.data), decode_choices=False)
            except Exception as err:  # cantools: DecodeError, or a short frame's struct error
                stats.undecodable[message.name] = stats.undecodable.get(message.name, 0) + 1
                stats.first_undecodable.setdefault(
                    message.name, f"t {msg.timestamp:.6f} s, {len(msg.data)} bytes: "
                                  f"{err or type(err).__name__}")
                continue
            counter = counters.get(message.name)
            count = None
            if counter is not None:
                raw = decoded.get(counter.signal)
                if not isinstance(raw, (int, float)):
                    stats.undecodable[message.name] = stats.undecodable.get(message.name, 0) + 1
                    stats.first_undecodable.setdefault(
                        message.name, f"t {msg.timestamp:.6f} s: no {counter.signal}")
                    continue
                count = int(round((float(raw) - counter.offset) / counter.scale))
            stats.frames[message.name] = stats.frames.get(message.name, 0) + 1
            for column, signal_name, factor in wanted[message.name]:
                value = decoded.get(signal_name)
                if isinstance(value, (int, float)):  # absent: another multiplexer value
                    samples[column][0].append(float(msg.timestamp))
                    samples[column][1].append(float(value) * factor)
                    if count is not None:
                        counts[column].append(count)
    except LogReadError as err:
        raise LogImportError(str(err)) from None
    for name, seen in channels.items():
        if len(seen) > 1:
            raise LogImportError(f"{path}: message {name} is on channels "
                                 f"{', '.join(sorted(seen))}: pick one with --source-channel")
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    out_counts: dict[str, np.ndarray] = {}
    for column, (times, values) in samples.items():
        if not times:
            source = sources[column]
            raise LogImportError(f"{path}: no frame of {source.message} (id "
                                 f"0x{db.get_message_by_name(source.message).frame_id:x}) "
                                 f"carries {source.signal} for {column}"
                                 + (f" on channel {source_channel}" if source_channel else ""))
        t, v = np.asarray(times), np.asarray(values)
        order = np.argsort(t, kind="stable")
        out[column] = (t[order], v[order])
        if column in counts:
            out_counts[column] = np.asarray(counts[column], dtype=np.int64)[order]
    return out, out_counts, stats


@dataclass
class SampleGrid:
    """The accelerometers' common grid: slot j at t0_s + j * period_s."""

    t0_s: float
    period_s: float
    n_slots: int
    slot: dict[str, np.ndarray]  # column -> slot index of each of its samples


def _fit_grid(t: np.ndarray, column: str, source: SignalSource) -> tuple[float, float]:
    """(t0, period) fitted to one signal's timestamps."""
    dt = np.diff(t)
    if len(t) < 2 or not (dt > 0).any():
        raise LogImportError(f"{column} ({source.spec}): {len(t)} frames, too few to give a "
                             f"sample rate")
    period = float(np.median(dt[dt > 0]))
    index = np.concatenate(([0], np.cumsum(np.maximum(1, np.rint(dt / period)))))
    for _ in range(2):  # refit rate and phase on the nearest slots (a clock's drift)
        period, t0 = (float(x) for x in np.polyfit(index, t, 1))
        index = np.rint((t - t0) / period)
    return t0, period


def _counted_steps(t: np.ndarray, count: np.ndarray, modulus: int, period_s: float,
                   column: str, source: SignalSource) -> np.ndarray:
    """Slots from frame 0 by the message's counter: each step is the counter's increment
    modulo `modulus`, plus the whole turns of the counter that the time between the frames
    holds (a pause longer than a turn). Timestamp jitter does not enter."""
    step = np.diff(count) % modulus
    repeated = np.flatnonzero(step == 0)
    if len(repeated):
        k = int(repeated[0]) + 1
        raise LogImportError(f"{column} ({source.spec}): the frame at {t[k]:.6f} s repeats "
                             f"the counter {int(count[k])} of the frame before (a message "
                             f"logged twice, or a counter that does not count)")
    step = step + modulus * np.rint((np.diff(t) / period_s - step) / modulus)
    backwards = np.flatnonzero(step < 1)
    if len(backwards):
        k = int(backwards[0]) + 1
        raise LogImportError(f"{column} ({source.spec}): the counter and the timestamps "
                             f"disagree at {t[k]:.6f} s (frames out of order?)")
    return np.concatenate(([0], np.cumsum(step))).astype(np.int64)


def _fit_counted(t: np.ndarray, count: np.ndarray, modulus: int, column: str,
                 source: SignalSource) -> tuple[float, float]:
    """(t0, period) of a counted signal: a line through its times against its counted
    slots (first period: the median time per counted step)."""
    step = np.diff(count) % modulus
    dt = np.diff(t)
    ok = (step > 0) & (dt > 0)
    if not ok.any():
        raise LogImportError(f"{column} ({source.spec}): {len(t)} frames, too few to give a "
                             f"sample rate")
    period = float(np.median(dt[ok] / step[ok]))
    for _ in range(2):
        r = _counted_steps(t, count, modulus, period, column, source)
        period, t0 = (float(x) for x in np.polyfit(r, t, 1))
    return t0, period


def sample_grid(series: dict[str, tuple[np.ndarray, np.ndarray]],
                sources: dict[str, SignalSource],
                counts: dict[str, np.ndarray] | None = None,
                counters: dict[str, Counter] | None = None) -> SampleGrid:
    """The grid of the accelerometer signals (see the module docstring); `counts` and
    `counters`: the columns whose message has a counter get their slots from it."""
    counts, counters = counts or {}, counters or {}
    accel = [c for c in sources if sources[c].kind in ("body", "wheel")]
    ref = next(c for c in accel if c.startswith("body_"))
    if ref in counts:
        t0, period = _fit_counted(series[ref][0], counts[ref],
                                  counters[sources[ref].message].modulus, ref, sources[ref])
    else:
        t0, period = _fit_grid(series[ref][0], ref, sources[ref])
    if 1.0 / period < MIN_RATE_HZ * (1 - 1e-9):
        raise LogImportError(f"{ref} ({sources[ref].spec}): sample rate {1.0 / period:.4g} Hz "
                             f"is below {MIN_RATE_HZ:g} Hz")
    slots: dict[str, np.ndarray] = {}
    for column in accel:
        t = series[column][0]
        pause = np.flatnonzero(np.diff(t) > MAX_PAUSE_S)
        if len(pause):
            k = int(pause[0])
            raise LogImportError(f"{column} ({sources[column].spec}): no frame from "
                                 f"{t[k]:.6f} s to {t[k + 1]:.6f} s (more than {MAX_PAUSE_S:g} "
                                 f"s: two drives in one log?); import each drive on its own")
        own = period if column == ref else (
            _fit_counted(t, counts[column], counters[sources[column].message].modulus,
                         column, sources[column]) if column in counts
            else _fit_grid(t, column, sources[column]))[1]
        if abs(own / period - 1.0) > RATE_TOLERANCE:
            raise LogImportError(f"{column} ({sources[column].spec}) is sent at "
                                 f"{1.0 / own:.4g} Hz, {ref} ({sources[ref].spec}) at "
                                 f"{1.0 / period:.4g} Hz: the accelerometer signals must "
                                 f"share one rate")
        u = (t - t0) / period
        if column in counts:
            r = _counted_steps(t, counts[column], counters[sources[column].message].modulus,
                               period, column, sources[column])
            slots[column] = r + int(np.rint(np.median(u - r)))
            continue
        phase = float(np.angle(np.mean(np.exp(2j * np.pi * u)))) / (2 * np.pi)
        index = np.rint(u - phase).astype(np.int64)
        twice = np.flatnonzero(np.diff(index) == 0)
        if len(twice):
            k = int(twice[0])
            raise LogImportError(f"{column} ({sources[column].spec}): frames at "
                                 f"{t[k]:.6f} s and {t[k + 1]:.6f} s fall in one sample slot "
                                 f"of the {1.0 / period:.4g} Hz grid (timestamps jitter by "
                                 f"more than half a period, or the message is logged twice; "
                                 f"if {sources[column].message} has an alive counter, give it "
                                 f"with --counter {sources[column].message}.SIGNAL)")
        slots[column] = index
    low = min(int(s[0]) for s in slots.values())
    n = max(int(s[-1]) for s in slots.values()) - low + 1
    return SampleGrid(t0 + low * period, period, n, {c: s - low for c, s in slots.items()})


@dataclass
class LogImport:
    """The ECU's inputs from a foreign log, on the bus grid, with what was left out."""

    samples: BusSamples
    present: dict[str, np.ndarray]  # corner -> bool per bus tick: False = ACCEL frame left out
    input_rate_hz: float
    input_slots: int
    incomplete_slots: dict[str, int]  # corner -> grid slots missing its body or wheel sample
    speed_held_ticks: int
    stats: DecodeStats
    sources: dict[str, SignalSource]

    @property
    def left_out(self) -> dict[str, int]:
        return {c: int(np.count_nonzero(~p)) for c, p in self.present.items()}


def import_log(path: str | PathLike[str], db: Any, sources: dict[str, SignalSource],
               units: dict[str, str | None] | None = None, source_channel: str | None = None,
               add_gravity: bool = False, bus_rate_hz: int | None = None,
               counters: dict[str, Counter] | None = None) -> LogImport:
    """Decode, grid, check and resample a foreign log (see the module docstring)."""
    bus_rate_hz = bus_rate_hz or accel_sample_rate_hz()
    series, counts, stats = read_signals(path, db, sources, units or {}, source_channel,
                                         counters)
    grid = sample_grid(series, sources, counts, counters)
    corners = tuple(c for c in CSV_CORNERS if f"body_{c}" in sources)
    accel = [f"{k}_{c}" for c in corners for k in ("body", "wheel")]
    seen: dict[str, np.ndarray] = {}
    for column in accel:
        seen[column] = np.zeros(grid.n_slots, bool)
        seen[column][grid.slot[column]] = True
    have = {c: seen[f"body_{c}"] & seen[f"wheel_{c}"] for c in corners}
    complete = np.flatnonzero(np.logical_or.reduce(list(have.values())))
    if len(complete) < 2:
        raise LogImportError(f"{path}: the accelerometer signals share fewer than 2 sample "
                             f"slots: nothing to import")
    first, last = int(complete[0]), int(complete[-1])
    n = last - first + 1
    have = {c: h[first:last + 1] for c, h in have.items()}
    slot_time_s = grid.t0_s + (first + np.arange(n)) * grid.period_s
    values: dict[str, np.ndarray] = {}
    for column in accel:
        index = grid.slot[column] - first
        keep = (index >= 0) & (index < n)
        v = np.full(n, np.nan)
        v[index[keep]] = series[column][1][keep]
        if add_gravity:
            v += STANDARD_GRAVITY_MPS2
        valid = np.flatnonzero(~np.isnan(v))
        if len(valid) < 2:
            raise LogImportError(f"{path}: {column} ({sources[column].spec}): fewer than 2 "
                                 f"samples where the other accelerometers have theirs")
        hint = f"--signal {column}=-{sources[column].spec}".replace("=--", "=")
        problem = accel_level_problem(v[valid], hint)
        if problem:
            raise LogImportError(f"{path}: {column} ({sources[column].spec}): {problem}")
        values[column] = np.interp(np.arange(n), valid, v[valid])  # bridged, never sent
    t_speed, v_speed = series["speed_kph"]
    rides = {c: np.interp(slot_time_s, *series[f"ride_{c}"]) for c in corners
             if f"ride_{c}" in series}
    rate_hz = 1.0 / grid.period_s
    data = MeasuredData(str(path), slot_time_s, np.interp(slot_time_s, t_speed, v_speed),
                        corners, {c: values[f"body_{c}"] for c in corners},
                        {c: values[f"wheel_{c}"] for c in corners}, rate_hz, rides)
    samples = to_bus_samples(data, bus_rate_hz)
    tick_s = source_time_s(float(slot_time_s[0]), len(samples.time_s), rate_hz, bus_rate_hz)
    half_s = _filter_half_s(rate_hz, bus_rate_hz)
    present = {c: _ticks_clear_of_gaps(tick_s - slot_time_s[0], have[c], grid.period_s,
                                       half_s) for c in corners}
    nearest = np.searchsorted(t_speed, tick_s)
    gap_s = np.minimum(np.abs(tick_s - t_speed[np.clip(nearest - 1, 0, None)]),
                       np.abs(t_speed[np.clip(nearest, None, len(t_speed) - 1)] - tick_s))
    return LogImport(samples, present, rate_hz, n,
                     {c: int(n - np.count_nonzero(h)) for c, h in have.items()},
                     int(np.count_nonzero(gap_s > SPEED_HOLD_S)), stats, sources)


def _filter_half_s(rate_hz: float, bus_rate_hz: int) -> float | None:
    """The anti-alias filter's half-length in input seconds; None where the samples pass
    unfiltered (the input at the bus rate)."""
    up, down = resample_ratio(rate_hz, bus_rate_hz)
    if up == down:
        return None
    return (len(anti_alias_fir(up, down, rate_hz, bus_rate_hz)) - 1) / 2 / (rate_hz * up)


def _ticks_clear_of_gaps(tick_s: np.ndarray, have: np.ndarray, period_s: float,
                         half_s: float | None) -> np.ndarray:
    """True for each bus tick whose anti-alias filter (`half_s`, `_filter_half_s`) reaches
    no incomplete slot."""
    if half_s is None:
        return have[: len(tick_s)].copy()
    missing = np.concatenate(([0], np.cumsum(~have)))
    lo = np.clip(np.ceil((tick_s - half_s) / period_s - 1e-9).astype(np.int64), 0, len(have))
    hi = np.clip(np.floor((tick_s + half_s) / period_s + 1e-9).astype(np.int64) + 1, 0,
                 len(have))
    return np.asarray((missing[hi] - missing[lo]) == 0)


def load_dbc(path: str | PathLike[str]) -> Any:
    """The user's DBC (or ARXML, KCD, SYM: whatever cantools reads); LogImportError if not."""
    import cantools

    path = Path(path)
    if not path.is_file():
        raise LogImportError(f"{path}: no such file")
    try:
        return cantools.database.load_file(path, strict=False)
    except Exception as err:  # cantools raises its own ParseError, UnsupportedDatabaseFormat
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise LogImportError(f"{path}: not a database cantools can read ({first})") from None
