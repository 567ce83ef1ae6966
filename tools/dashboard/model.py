"""Dashboard state machine: fed decoded frames with their arrival time, emits events. No I/O."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any, NamedTuple

from dbc import CORNERS
from tools.dashboard.dtc import dtc_text, status_bits

HEALTH_EVENT_THRESHOLD_PCT = 1.0  # report a health change once it exceeds one point


@dataclass(frozen=True)
class DamperStatus:
    """A decoded DAMPER_STATUS_<corner> frame, physical units."""

    corner: str
    state: str
    health: float  # fraction of nominal damping, 1.0 = nominal
    confidence_pct: float
    saturation_count: int
    vrel_rms_mmps: float

    @property
    def health_pct(self) -> float:
        return 100.0 * self.health


@dataclass(frozen=True)
class DtcReport:
    """A decoded DTC_REPORT frame."""

    amber_lamp: bool
    dtc_index: int
    dtc_code: int
    dtc_status: int
    dtc_total: int


@dataclass(frozen=True)
class E2eError:
    """A frame of a known message that failed its E2E check (or could not be decoded)."""

    message: str
    reason: str
    # CRC-valid data that came with a sequence error: counted as an error, still shown
    accepted: DamperStatus | DtcReport | None = None


@dataclass(frozen=True)
class UnknownFrame:
    """A frame whose id is not in the DBC."""

    arbitration_id: int


@dataclass(frozen=True)
class DiagnosticFrame:
    """A UDS frame (ISO-TP) at the ECU's default diagnostic ids: a tester is talking."""

    arbitration_id: int


@dataclass(frozen=True)
class BusLost:
    """The bus went away; no frames will follow."""

    reason: str


# None: a valid frame the dashboard counts but does not display (accelerometers, speed, ...).
Frame = DamperStatus | DtcReport | E2eError | UnknownFrame | DiagnosticFrame | BusLost | None


class Event(NamedTuple):
    """Something worth one log line."""

    t_s: float
    kind: str  # "state" | "health" | "lamp" | "dtc" | "e2e" | "bus_lost"
    subject: str  # corner, DTC text, message name or "bus"
    text: str


@dataclass(frozen=True)
class DtcView:
    index: int
    code: int
    status: int

    @property
    def text(self) -> str:
        return dtc_text(self.code)

    @property
    def status_bits(self) -> tuple[str, ...]:
        return status_bits(self.status)


@dataclass(frozen=True)
class BusStats:
    frames_total: int
    frames_per_s: float  # over the last window
    bus_load_pct: float  # over the last window
    unknown_frames: int
    e2e_errors: dict[str, int]
    diagnostic_frames: int = 0


class DashboardModel:
    """Latest corner status, DTCs and lamp, plus bus statistics over a sliding window.

    `feed(t_s, frame, frame_bits)` takes one received frame (its arrival time, what it decoded
    to, and its length on the wire) and returns the events it caused.
    """

    def __init__(
        self, bitrate_bps: int = 500_000, window_s: float = 1.0, time_scale: float = 1.0
    ) -> None:
        """`time_scale`: bus seconds per second of arrival time (a plant run at --speedup X
        sends X seconds of traffic per second); rates and loads are per second of bus time."""
        if bitrate_bps <= 0:
            raise ValueError(f"bitrate must be positive, got {bitrate_bps}")
        if window_s <= 0:
            raise ValueError(f"window must be positive, got {window_s} s")
        if not time_scale > 0:
            raise ValueError(f"time scale must be positive, got {time_scale}")
        self.bitrate_bps = bitrate_bps
        self.window_s = window_s
        self.time_scale = time_scale
        self.corners: dict[str, DamperStatus | None] = {c: None for c in CORNERS}
        self.dtcs: dict[int, DtcView] = {}
        self.dtc_total: int | None = None
        self.amber_lamp: bool | None = None
        self.bus_lost: str | None = None
        self.unknown_frames = 0
        self.diagnostic_frames = 0
        self.e2e_errors: dict[str, int] = {}
        self.frames_total = 0
        self.bits_total = 0
        self.events_total = 0
        self.first_t_s: float | None = None
        self.last_t_s: float | None = None
        self.peak_load_pct = 0.0
        self._reported_health_pct: dict[str, float] = {}
        self._window: deque[tuple[float, int]] = deque()
        self._window_bits = 0

    # --- input -----------------------------------------------------------------------------
    def feed(self, t_s: float, frame: Frame, frame_bits: int = 0) -> list[Event]:
        if self.first_t_s is None:
            self.first_t_s = t_s
        self.last_t_s = max(t_s, self.last_t_s if self.last_t_s is not None else t_s)
        if isinstance(frame, BusLost):
            events = self._on_bus_lost(t_s, frame)
        else:
            self._count(t_s, frame_bits)
            if isinstance(frame, DamperStatus):
                events = self._on_damper_status(t_s, frame)
            elif isinstance(frame, DtcReport):
                events = self._on_dtc_report(t_s, frame)
            elif isinstance(frame, E2eError):
                self.e2e_errors[frame.message] = self.e2e_errors.get(frame.message, 0) + 1
                text = f"E2E error {frame.message}: {frame.reason}"
                events = [Event(t_s, "e2e", frame.message, text)]
                if isinstance(frame.accepted, DamperStatus):
                    events += self._on_damper_status(t_s, frame.accepted)
                elif isinstance(frame.accepted, DtcReport):
                    events += self._on_dtc_report(t_s, frame.accepted)
            elif isinstance(frame, UnknownFrame):
                self.unknown_frames += 1
                events = []
            elif isinstance(frame, DiagnosticFrame):
                self.diagnostic_frames += 1
                events = []
            else:
                events = []
        self.events_total += len(events)
        return events

    def _count(self, t_s: float, frame_bits: int) -> None:
        self.frames_total += 1
        self.bits_total += frame_bits
        self._window.append((t_s, frame_bits))
        self._window_bits += frame_bits
        self._evict(t_s)
        self.peak_load_pct = max(self.peak_load_pct, self._load_pct())

    def _evict(self, now_s: float) -> None:
        while self._window and self._window[0][0] <= now_s - self.window_s:
            self._window_bits -= self._window.popleft()[1]

    def _load_pct(self) -> float:
        return 100.0 * self._window_bits / (self.bitrate_bps * self.window_s * self.time_scale)

    def _on_damper_status(self, t_s: float, status: DamperStatus) -> list[Event]:
        corner = status.corner
        if corner not in self.corners:
            raise ValueError(f"unknown corner {corner!r}")
        previous = self.corners[corner]
        self.corners[corner] = status
        events = []
        if previous is None or previous.state != status.state:
            before = previous.state if previous is not None else "-"
            events.append(Event(t_s, "state", corner, f"state {corner} {before} -> {status.state}"))
        reported = self._reported_health_pct.get(corner)
        if reported is None or abs(status.health_pct - reported) > HEALTH_EVENT_THRESHOLD_PCT:
            before_text = f"{reported:.1f}%" if reported is not None else "-"
            events.append(
                Event(
                    t_s,
                    "health",
                    corner,
                    f"health {corner} {before_text} -> {status.health_pct:.1f}%",
                )
            )
            self._reported_health_pct[corner] = status.health_pct
        return events

    def _on_dtc_report(self, t_s: float, report: DtcReport) -> list[Event]:
        events = []
        if report.amber_lamp != self.amber_lamp:
            self.amber_lamp = report.amber_lamp
            lamp_text = "ON" if report.amber_lamp else "OFF"
            events.append(Event(t_s, "lamp", "lamp", f"SERVICE DAMPER lamp {lamp_text}"))
        self.dtc_total = report.dtc_total
        new = DtcView(report.dtc_index, report.dtc_code, report.dtc_status)
        old = self.dtcs.get(report.dtc_index)
        self.dtcs[report.dtc_index] = new
        if old is None or old.code != new.code:
            events.append(
                Event(
                    t_s,
                    "dtc",
                    new.text,
                    f"DTC {new.text} status 0x{new.status:02X} [{', '.join(new.status_bits)}]",
                )
            )
        elif old.status != new.status:
            set_bits = [f"+{n}" for n in status_bits(new.status & ~old.status)]
            cleared = [f"-{n}" for n in status_bits(old.status & ~new.status)]
            events.append(
                Event(
                    t_s,
                    "dtc",
                    new.text,
                    f"DTC {new.text} status 0x{old.status:02X} -> 0x{new.status:02X} "
                    f"{' '.join(set_bits + cleared)}",
                )
            )
        return events

    def _on_bus_lost(self, t_s: float, lost: BusLost) -> list[Event]:
        if self.bus_lost is not None:
            return []
        self.bus_lost = lost.reason
        return [Event(t_s, "bus_lost", "bus", f"bus lost: {lost.reason}")]

    # --- output ----------------------------------------------------------------------------
    def stats(self, now_s: float | None = None) -> BusStats:
        """Bus statistics; `now_s` (same clock as `feed`) ages the window when frames stop."""
        if now_s is not None:
            self._evict(now_s)
        return BusStats(
            frames_total=self.frames_total,
            frames_per_s=len(self._window) / (self.window_s * self.time_scale),
            bus_load_pct=self._load_pct(),
            unknown_frames=self.unknown_frames,
            e2e_errors=dict(self.e2e_errors),
            diagnostic_frames=self.diagnostic_frames,
        )

    def duration_s(self) -> float:
        if self.first_t_s is None or self.last_t_s is None:
            return 0.0
        return self.last_t_s - self.first_t_s

    def summary(self) -> dict[str, Any]:
        """Everything worth keeping after exit, JSON-able; corners keyed FL..RR as in the DBC.
        Rates and loads are per second of bus time (see `time_scale`)."""
        duration_s = self.duration_s()
        bus_s = duration_s * self.time_scale
        corners: dict[str, Any] = {}
        for corner, status in self.corners.items():
            corners[corner] = (
                None
                if status is None
                else {
                    "state": status.state,
                    "health_pct": round(status.health_pct, 3),
                    "confidence_pct": status.confidence_pct,
                    "saturation_count": status.saturation_count,
                    "vrel_rms_mmps": status.vrel_rms_mmps,
                }
            )
        return {
            "duration_s": round(duration_s, 3),
            "frames_total": self.frames_total,
            "frames_per_s": round(self.frames_total / bus_s, 1) if bus_s > 0 else 0.0,
            "bus_load_pct": round(100.0 * self.bits_total / (self.bitrate_bps * bus_s), 2)
            if bus_s > 0
            else 0.0,
            "bus_load_peak_pct": round(self.peak_load_pct, 2),
            "bitrate_bps": self.bitrate_bps,
            "time_scale": self.time_scale,
            "unknown_frames": self.unknown_frames,
            "diagnostic_frames": self.diagnostic_frames,
            "e2e_errors": dict(sorted(self.e2e_errors.items())),
            "amber_lamp": self.amber_lamp,
            "corners": corners,
            "dtc_total": self.dtc_total,
            "dtcs": [
                {
                    "index": d.index,
                    "code": d.text,
                    "code_raw": d.code,
                    "status": d.status,
                    "status_bits": list(d.status_bits),
                }
                for d in sorted(self.dtcs.values(), key=lambda d: d.index)
            ],
            "bus_lost": self.bus_lost,
            "events": self.events_total,
        }
