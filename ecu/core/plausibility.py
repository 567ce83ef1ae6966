"""Streaming integer sensor-plausibility monitors, one set per corner: signal lost, E2E
failure rate, stuck, saturated, implausible static level. Each tick yields a
``ecu.core.dtc.Report`` per monitor, in ``ecu.core.dtc.SENSOR_KINDS`` order."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ecu.core.dtc import N_CORNERS, Report
from ecu.core.fixmath import Q15_MAX, U16_MAX, rshift_round

ONE_G_Q4_11 = 2048  # +1 g specific force at rest, in accelerometer counts

_NC = int(Report.NOT_COMPLETE)
_PP = int(Report.PREPASSED)
_PF = int(Report.PREFAILED)


@dataclass(frozen=True)
class PlausibilityParams:
    """Monitor thresholds, in 5 ms ticks and Q4.11 counts.

    - ``lost_ticks``: consecutive ticks without a valid sample before "signal lost" prefails.
    - ``e2e_window_ticks`` / ``e2e_max_invalid``: a window prefails when more ticks than this
      were invalid (but not all: a window without any valid sample is "lost", not E2E).
    - ``stuck_ticks``: valid samples with an unchanged raw value before "stuck" prefails,
      judged only while another channel of the vehicle moves (else NOT_COMPLETE).
    - ``sat_level_q4_11``: ``|raw| >= this`` counts as saturated (default: full scale).
    - ``level_window_log2``: the static-level window is ``2**n`` valid samples (mean by shift);
      ``level_tol_q4_11``: allowed ``|mean - 1 g|``.
    - ``clip_min_q4_11``: a valid sample that repeats the previous one exactly at
      ``|raw| >= this`` is a clip (the flat top of a sensor at its range, whatever the range;
      the estimator's ``flat_clip_min_raw`` rule), as is a saturated sample.
    - ``level_max_clipped_log2``: a level window with more than ``2**-n`` of its samples
      clipped is not judged (NOT_COMPLETE): a clipped signal's mean is not its mean, and a
      rough road clips a small-range sensor on one side more than on the other.
    """

    lost_ticks: int = 20
    e2e_window_ticks: int = 200
    e2e_max_invalid: int = 20
    stuck_ticks: int = 100
    sat_level_q4_11: int = Q15_MAX
    level_window_log2: int = 11
    level_tol_q4_11: int = 512
    clip_min_q4_11: int = 8191
    level_max_clipped_log2: int = 6

    def __post_init__(self) -> None:
        if not 1 <= self.lost_ticks <= U16_MAX:
            raise ValueError(f"lost_ticks must be 1..65535, got {self.lost_ticks}")
        if not 1 <= self.e2e_window_ticks <= U16_MAX:
            raise ValueError(f"e2e_window_ticks must be 1..65535, got {self.e2e_window_ticks}")
        if not 0 <= self.e2e_max_invalid < self.e2e_window_ticks:
            raise ValueError("e2e_max_invalid must be 0..e2e_window_ticks-1")
        if not 2 <= self.stuck_ticks <= U16_MAX:
            raise ValueError(f"stuck_ticks must be 2..65535, got {self.stuck_ticks}")
        if not 1 <= self.sat_level_q4_11 <= Q15_MAX:
            raise ValueError(f"sat_level_q4_11 must be 1..32767, got {self.sat_level_q4_11}")
        if not 4 <= self.level_window_log2 <= 16:
            raise ValueError(f"level_window_log2 must be 4..16, got {self.level_window_log2}")
        if not 0 < self.level_tol_q4_11 <= Q15_MAX:
            raise ValueError(f"level_tol_q4_11 must be 1..32767, got {self.level_tol_q4_11}")
        if not 1 <= self.clip_min_q4_11 <= Q15_MAX:
            raise ValueError(f"clip_min_q4_11 must be 1..32767, got {self.clip_min_q4_11}")
        if not 0 <= self.level_max_clipped_log2 <= self.level_window_log2:
            raise ValueError("level_max_clipped_log2 must be 0..level_window_log2, got "
                             f"{self.level_max_clipped_log2}")


class ChannelMonitor:
    """Stuck, saturated and static-level monitors of one accelerometer channel.

    State: last raw (s16), unchanged-run length (u16, saturating), level sum and count, and
    the clipped samples of the current level window (u16, saturating).

    Scaling and overflow: the level sum of ``2**n`` int16 samples needs ``16 + n`` bits, so
    for n <= 16 it fits an int32 word (2**16 x -32768 is exactly INT32_MIN); the mean is a
    rounding shift.
    """

    __slots__ = ("params", "last_raw_s16", "run_u16", "level_sum_s32", "level_count_u32",
                 "level_clipped_u16")

    def __init__(self, params: PlausibilityParams) -> None:
        self.params = params
        self.last_raw_s16 = 0
        self.run_u16 = 0
        self.level_sum_s32 = 0
        self.level_count_u32 = 0
        self.level_clipped_u16 = 0

    def update_run(self, raw_s16: int) -> None:
        if raw_s16 == self.last_raw_s16:
            if self.run_u16 < U16_MAX:
                self.run_u16 += 1
        else:
            self.run_u16 = 0
            self.last_raw_s16 = raw_s16

    def is_stuck(self) -> bool:
        return self.run_u16 + 1 >= self.params.stuck_ticks  # run counts repeats, not samples

    def saturated(self, raw_s16: int) -> int:
        lvl = self.params.sat_level_q4_11
        return _PF if raw_s16 >= lvl or raw_s16 <= -lvl else _PP

    def clipped(self, raw_s16: int) -> bool:
        """`raw_s16` (already passed to `update_run`) is saturated or a flat-top repeat."""
        p = self.params
        mag = -raw_s16 if raw_s16 < 0 else raw_s16
        return mag >= p.sat_level_q4_11 or (self.run_u16 > 0 and mag >= p.clip_min_q4_11)

    def level(self, raw_s16: int) -> int:
        """Add one sample; at each full window, compare the mean with +1 g (windows with too
        many clipped samples: NOT_COMPLETE)."""
        p = self.params
        self.level_sum_s32 += raw_s16
        self.level_count_u32 += 1
        if self.clipped(raw_s16) and self.level_clipped_u16 < U16_MAX:
            self.level_clipped_u16 += 1
        n = p.level_window_log2
        if self.level_count_u32 < (1 << n):
            return _NC
        mean_q4_11 = rshift_round(self.level_sum_s32, n)
        too_clipped = self.level_clipped_u16 > (1 << (n - p.level_max_clipped_log2))
        self.level_sum_s32 = 0
        self.level_count_u32 = 0
        self.level_clipped_u16 = 0
        if too_clipped:
            return _NC
        dev = mean_q4_11 - ONE_G_Q4_11
        if dev < 0:
            dev = -dev
        return _PF if dev > self.params.level_tol_q4_11 else _PP


class CornerMonitor:
    """Frame-level monitors (signal lost, E2E rate) and the two channel monitors."""

    __slots__ = ("params", "missing_u16", "e2e_ticks_u16", "e2e_invalid_u16", "body", "wheel")

    def __init__(self, params: PlausibilityParams) -> None:
        self.params = params
        self.missing_u16 = 0
        self.e2e_ticks_u16 = 0
        self.e2e_invalid_u16 = 0
        self.body = ChannelMonitor(params)
        self.wheel = ChannelMonitor(params)

    def frame(self, ok: bool) -> tuple[int, int]:
        p = self.params
        if ok:
            self.missing_u16 = 0
            lost = _PP
        else:
            if self.missing_u16 < U16_MAX:
                self.missing_u16 += 1
            lost = _PF if self.missing_u16 >= p.lost_ticks else _NC
        self.e2e_ticks_u16 += 1
        if not ok:
            self.e2e_invalid_u16 += 1
        e2e = _NC
        if self.e2e_ticks_u16 >= p.e2e_window_ticks:
            if self.e2e_invalid_u16 < self.e2e_ticks_u16:  # some valid: a rate, not a loss
                e2e = _PF if self.e2e_invalid_u16 > p.e2e_max_invalid else _PP
            self.e2e_ticks_u16 = 0
            self.e2e_invalid_u16 = 0
        return lost, e2e


class PlausibilityBank:
    """All corners. ``step`` returns, per corner, the 8 results in SENSOR_KINDS order:
    (frame lost, frame E2E, body stuck, body saturated, body level, wheel stuck,
    wheel saturated, wheel level)."""

    __slots__ = ("params", "corners")

    def __init__(self, params: PlausibilityParams | None = None) -> None:
        self.params = params if params is not None else PlausibilityParams()
        self.corners = tuple(CornerMonitor(self.params) for _ in range(N_CORNERS))

    def step(
        self,
        body_q4_11: Sequence[int],
        wheel_q4_11: Sequence[int],
        sample_ok: Sequence[bool],
    ) -> tuple[tuple[int, ...], ...]:
        for c in range(N_CORNERS):
            if sample_ok[c]:
                self.corners[c].body.update_run(body_q4_11[c])
                self.corners[c].wheel.update_run(wheel_q4_11[c])
        # stuck is judged against the other channels: count channels that currently move
        moving = 0
        for c in range(N_CORNERS):
            cm = self.corners[c]
            if sample_ok[c]:
                moving += (0 if cm.body.is_stuck() else 1) + (0 if cm.wheel.is_stuck() else 1)
        out = []
        for c in range(N_CORNERS):
            cm = self.corners[c]
            lost, e2e = cm.frame(sample_ok[c])
            if not sample_ok[c]:
                out.append((lost, e2e, _NC, _NC, _NC, _NC, _NC, _NC))
                continue
            b, w = body_q4_11[c], wheel_q4_11[c]
            out.append(
                (
                    lost,
                    e2e,
                    _stuck_result(cm.body, moving),
                    cm.body.saturated(b),
                    cm.body.level(b),
                    _stuck_result(cm.wheel, moving),
                    cm.wheel.saturated(w),
                    cm.wheel.level(w),
                )
            )
        return tuple(out)


def _stuck_result(ch: ChannelMonitor, moving: int) -> int:
    if not ch.is_stuck():
        return _PP
    # a stuck channel is not among the movers; anyone else moving makes it implausible
    return _PF if moving > 0 else _NC
