"""EcuCore: the firmware's one entry point. Ticks in (ints), corner status and DTCs out.

Per tick: plausibility monitors (accelerometers, and the ride-height monitor, which decides
which ride values the estimator may average and use) -> the damper estimator -> DTC manager
(sensor, load and ride-height DTCs), and once per estimator window (1 s) each corner's
damper verdict
(PREFAILED when confidently worn, PREPASSED when confidently OK, else NOT_COMPLETE, which
freezes the Dem debounce counter). A corner whose sensors are failing shows SENSOR_FAULT.

Variant coding (`fitted`): a corner coded as not fitted (a quarter-car test rig, a log of
one corner or one axle) has no sensor, load or damper test; the estimator sees it at rest
(+1 g, no motion), so its axle partner is judged alone, as a quarter car.
"""

from __future__ import annotations

from typing import NamedTuple

from ecu.core.calibration import Calibration
from ecu.core.dtc import (
    DTC_CODES,
    DTC_TABLE,
    N_CORNERS,
    N_DTC,
    SENSOR_KINDS,
    SNAPSHOT_WORDS,
    TF,
    DtcManager,
    Report,
)
from ecu.core.estimator import (
    NO_VERDICT_LOAD,
    OK,
    SENSOR_FAULT,
    WORN,
    DamperEstimator,
)
from ecu.core.fixmath import usat
from ecu.core.freeze_frame import FreezeFrames
from ecu.core.plausibility import PlausibilityBank
from ecu.core.ride_monitor import FAILED, PASSED, RideMonitor

_NC = int(Report.NOT_COMPLETE)
_PP = int(Report.PREPASSED)
_PF = int(Report.PREFAILED)
_NO_DAMPER = (_NC, _NC, _NC, _NC)
ALL_FITTED = (True, True, True, True)
_AT_REST_Q4_11 = 2048  # +1 g: what the estimator sees of a corner that is not fitted
_NO_SENSOR_TEST = (_NC,) * len(SENSOR_KINDS)
#: words of the DTC memory's snapshot (`DtcManager.snapshot`); the freeze frames follow
DTC_SNAPSHOT_WORDS = SNAPSHOT_WORDS


class CoreInput(NamedTuple):
    tick: int  # 200 Hz sample ticks (unwrapped)
    body_q4_11: tuple[int, int, int, int]  # FL, FR, RL, RR raw counts
    wheel_q4_11: tuple[int, int, int, int]
    sample_ok: tuple[bool, bool, bool, bool]  # frame present for this tick and E2E-valid
    speed_q9_7: int  # latest VEHICLE_SPEED raw, -1 if unknown
    # RIDE_HEIGHT raw (0.05 mm, + = compression from the design ride height), FL FR RL RR
    ride_height_s12: tuple[int, int, int, int] = (0, 0, 0, 0)
    # a new E2E-valid RIDE_HEIGHT value arrived for this tick (False: none, or no sensor)
    ride_fresh: tuple[bool, bool, bool, bool] = (False, False, False, False)


class CornerStatus(NamedTuple):
    state: int
    health_q15: int
    confidence_halfpct: int
    saturation_count: int
    vrel_rms_q6_mmps: int


class CoreOutput(NamedTuple):
    corners: tuple[CornerStatus, CornerStatus, CornerStatus, CornerStatus]
    dtc_codes: tuple[int, ...]  # 3-byte DTC codes, fixed table order
    dtc_status: tuple[int, ...]  # ISO 14229-1 status bytes, same order
    amber_lamp: bool


class EcuCore:
    """Pure, deterministic step function around the estimator and the event memory."""

    def __init__(self, calibration: Calibration, dtc_snapshot: tuple[int, ...] | None = None,
                 fitted: tuple[bool, bool, bool, bool] = ALL_FITTED):
        if not isinstance(calibration, Calibration):
            raise ValueError("EcuCore needs an ecu.core.calibration.Calibration")
        if len(fitted) != 4 or not any(fitted) or not all(f in (True, False) for f in fitted):
            raise ValueError(f"fitted must be 4 bools (FL FR RL RR), at least one True; "
                             f"got {fitted!r}")
        self.cal = calibration
        self.fitted: tuple[bool, bool, bool, bool] = (
            bool(fitted[0]), bool(fitted[1]), bool(fitted[2]), bool(fitted[3]))
        self._all_fitted = all(self.fitted)
        self.estimator = DamperEstimator(calibration, self.fitted)
        self.plausibility = PlausibilityBank()
        self.ride_monitor = RideMonitor()
        self.estimator.ride_trusted = [False] * 4  # until the monitor passes a corner
        dtc_words, ff_words = split_snapshot(dtc_snapshot)
        self.dtc = DtcManager(snapshot=dtc_words)
        self.freeze = FreezeFrames(N_DTC, ff_words)
        # held values; +1 g at rest until a sample arrives (forever for a corner not fitted)
        self._last_body = [_AT_REST_Q4_11] * 4
        self._last_wheel = [_AT_REST_Q4_11] * 4
        self._period = calibration.solve_period_ticks

    def start_operation_cycle(self) -> None:
        self.dtc.start_operation_cycle()
        self.freeze.start_operation_cycle()

    def dtc_snapshot(self) -> tuple[int, ...]:
        """The non-volatile memory: the DTC memory's words, then the freeze frames'."""
        return self.dtc.snapshot() + self.freeze.snapshot()

    def latest_samples(self, corner: int) -> tuple[int, int, int]:
        """(body, wheel) counts of the corner's latest valid sample (+1 g before one) and
        the RIDE_HEIGHT raw the estimator holds (0: none, or forgotten)."""
        return (self._last_body[corner], self._last_wheel[corner],
                self.estimator.rh_held_s16[corner])

    def clear_dtcs(self, index: int | None = None) -> None:
        """ClearDiagnosticInformation: every DTC (None) or DTC ``index``, freeze frames too."""
        if index is not None and not 0 <= index < N_DTC:
            raise ValueError(f"DTC index must be 0..{N_DTC - 1}, got {index}")
        self.dtc.clear(index)
        self.freeze.clear(index)

    def step(self, inp: CoreInput) -> CoreOutput:
        ok = inp.sample_ok
        body = list(inp.body_q4_11)
        wheel = list(inp.wheel_q4_11)
        ride_fresh = inp.ride_fresh
        if not self._all_fitted:
            fit = self.fitted
            ok = (ok[0] and fit[0], ok[1] and fit[1], ok[2] and fit[2], ok[3] and fit[3])
            ride_fresh = (ride_fresh[0] and fit[0], ride_fresh[1] and fit[1],
                          ride_fresh[2] and fit[2], ride_fresh[3] and fit[3])
        for c in range(4):
            if ok[c]:
                self._last_body[c] = body[c]
                self._last_wheel[c] = wheel[c]
            else:  # hold the last sample; the estimator gates the axle
                body[c] = self._last_body[c]
                wheel[c] = self._last_wheel[c]
        sensors = self.plausibility.step(inp.body_q4_11, inp.wheel_q4_11, ok)
        est_ok = ok
        if not self._all_fitted:
            fit = self.fitted
            sensors = tuple(res if fit[c] else _NO_SENSOR_TEST for c, res in enumerate(sensors))
            # a corner not fitted holds +1 g (never ok above): at rest, no gate on its axle
            est_ok = (ok[0] or not fit[0], ok[1] or not fit[1], ok[2] or not fit[2],
                      ok[3] or not fit[3])
        est = self.estimator
        ride_reports, ride_fresh = self._ride_plausibility(body, wheel, ok, inp.ride_height_s12,
                                                           ride_fresh)
        est.step(tuple(body), tuple(wheel), est_ok, inp.ride_height_s12, ride_fresh)
        window_end = est.ticks % self._period == 0
        damper = list(_NO_DAMPER)
        load = [_NC, _NC, _NC, _NC]
        if window_end:
            for c in range(4):
                s = est.state[c]
                if not self.fitted[c]:
                    continue
                if s == WORN:
                    damper[c] = _PF
                elif s == OK:
                    damper[c] = _PP
                if est.n_est[c]:
                    load[c] = _PF if est.load_implausible(c) else _PP
        self.dtc.step(damper, sensors, load, ride_reports)
        corners = []
        for c in range(4):
            s = est.state[c]
            if not self.dtc.damper_enabled(c) and s != NO_VERDICT_LOAD:
                s = SENSOR_FAULT if self._sensor_failing(c) else s
            corners.append(CornerStatus(s, est.reported_health_q15(c), est.conf_halfpct[c],
                                        est.sat[c].count, est.vrel_rms_raw(c)))
        if self.dtc.n_tf_rose_u8:
            for index in self.dtc.take_tf_rises():
                self._freeze(index, inp, corners[DTC_TABLE[index].corner])
        self.freeze.tick()
        return CoreOutput(tuple(corners), DTC_CODES, self.dtc.status_bytes(),  # type: ignore[arg-type]
                          self.dtc.amber_lamp())

    def _ride_plausibility(self, body: list[int], wheel: list[int], ok: tuple[bool, ...],
                           ride_s12: tuple[int, ...], ride_fresh: tuple[bool, ...]
                           ) -> tuple[tuple[int, int, int, int], tuple[bool, bool, bool, bool]]:
        """The ride-height monitor's reports, and the ride values the estimator may average:
        fresh unless the corner's latest monitor window failed. The estimator uses them
        (`ride_trusted`) only once a window passed; a failed window makes it forget them."""
        est = self.estimator
        rh = est.rough_hold
        vr = est.vrel_rms_q8v
        vmin = self.cal.vrel_min_q8v
        usable = (not rh[0] and vr[0] >= vmin, not rh[1] and vr[1] >= vmin,
                  not rh[2] and vr[2] >= vmin, not rh[3] and vr[3] >= vmin)
        reports = self.ride_monitor.step(body, wheel, ok, ride_s12, ride_fresh, usable)
        v = self.ride_monitor.verdict_u8
        for c in range(4):
            if reports[c] == _PF:
                est.forget_ride(c)
            est.ride_trusted[c] = v[c] == PASSED
        return reports, (ride_fresh[0] and v[0] != FAILED, ride_fresh[1] and v[1] != FAILED,
                         ride_fresh[2] and v[2] != FAILED, ride_fresh[3] and v[3] != FAILED)

    def _freeze(self, index: int, inp: CoreInput, status: CornerStatus) -> None:
        """Capture DTC ``index``'s freeze frame: its corner as this tick left it."""
        c = DTC_TABLE[index].corner
        est = self.estimator
        self.freeze.capture(index, (
            inp.speed_q9_7 if 0 <= inp.speed_q9_7 <= 0xFFFF else -1,
            usat(status.state, 8), usat(status.health_q15, 16),
            usat(status.confidence_halfpct, 8), usat(status.vrel_rms_q6_mmps, 16),
            usat(est.ms_est_kg[c], 16), usat(est.ride_load_kg(c), 16),
            usat(est.stop_frac_q15[c], 16), 1 if est.ride_trusted[c] else 0,
            inp.body_q4_11[c], inp.wheel_q4_11[c], inp.ride_height_s12[c]))

    def _sensor_failing(self, c: int) -> bool:
        for kind in SENSOR_KINDS:
            if self.dtc.status_u8[int(kind) * N_CORNERS + c] & TF:
                return True
        return False


def split_snapshot(snapshot: tuple[int, ...] | None
                   ) -> tuple[tuple[int, ...] | None, tuple[int, ...] | None]:
    """(DTC memory words, freeze-frame words) of a stored snapshot; a snapshot of the DTC
    memory alone (written before the freeze frames existed) restores with none."""
    if snapshot is None:
        return None, None
    snapshot = tuple(snapshot)
    if len(snapshot) == DTC_SNAPSHOT_WORDS:
        return snapshot, None
    want = DTC_SNAPSHOT_WORDS + FreezeFrames.snapshot_words(N_DTC)
    if len(snapshot) != want:
        raise ValueError(f"DTC snapshot has {len(snapshot)} words, expected {want} (or "
                         f"{DTC_SNAPSHOT_WORDS} without freeze frames)")
    return snapshot[:DTC_SNAPSHOT_WORDS], snapshot[DTC_SNAPSHOT_WORDS:]
