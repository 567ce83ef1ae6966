"""The thesis's candidate indicators (section 4.3-4.4), per corner of a run, and the best
single threshold separating worn (h <= 0.75) from healthy (h >= 0.9) dampers.

The thesis looked at Zu - Zs, Au/As, Zu/Zs over time and the relative velocity spectrum near
10 Hz. As run-level scalars (the kindest reading: a whole run per decision, the plant's
true displacements where the thesis used them, which no car measures):
- `zu_zs_rms_m`: rms of the relative displacement zu - zs (truth, mean removed);
- `au_as_ratio`: rms wheel / rms body acceleration (the measured sensors, mean removed);
- `zu_zs_ratio`: rms zu / rms zs (truth, means removed); a sample-by-sample ratio is
  undefined at every zero crossing of zs, so the ratio of rms values stands in for it;
- `vrel_10hz_rms_mps`: rms of vu - vs (truth) band-passed 8-12 Hz (4th-order Butterworth,
  zero phase), the wheel-hop band where the thesis saw the dampers differ.
The first `SETTLE_S` seconds are dropped (start transient).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import signal

from dbc import CORNERS

INDICATORS = ("zu_zs_rms_m", "au_as_ratio", "zu_zs_ratio", "vrel_10hz_rms_mps")
LABELS = {"zu_zs_rms_m": "Zu-Zs rms (m)", "au_as_ratio": "Au/As rms ratio",
          "zu_zs_ratio": "Zu/Zs rms ratio", "vrel_10hz_rms_mps": "Vrel 8-12 Hz rms (m/s)"}
SETTLE_S = 5.0
BAND_HZ = (8.0, 12.0)


def _rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean((x - x.mean()) ** 2))) if x.size else float("nan")


def corner_indicators(truth: dict[str, np.ndarray], body_mps2: np.ndarray,
                      wheel_mps2: np.ndarray, corner: str, rate_hz: float = 200.0
                      ) -> dict[str, float]:
    """The four indicators of one corner (lower-case key, e.g. 'fl')."""
    k0 = int(SETTLE_S * rate_hz)
    zs = np.asarray(truth[f"zs_{corner}_m"])[k0:]
    zu = np.asarray(truth[f"zu_{corner}_m"])[k0:]
    vrel = (np.asarray(truth[f"vu_{corner}_mps"]) - np.asarray(truth[f"vs_{corner}_mps"]))[k0:]
    sos = signal.butter(4, BAND_HZ, btype="bandpass", fs=rate_hz, output="sos")
    band = signal.sosfiltfilt(sos, vrel) if vrel.size > 60 else vrel
    rs = _rms(zs)
    ab = _rms(np.asarray(body_mps2)[k0:])
    return {
        "zu_zs_rms_m": _rms(zu - zs),
        "au_as_ratio": _rms(np.asarray(wheel_mps2)[k0:]) / ab if ab > 0 else float("nan"),
        "zu_zs_ratio": _rms(zu) / rs if rs > 0 else float("nan"),
        "vrel_10hz_rms_mps": _rms(band),
    }


def run_indicators(view: Any) -> list[dict[str, float]]:
    """Indicators of each corner FL..RR of a run (SimResult-like: truth, body/wheel_mps2)."""
    out = []
    for c in CORNERS:
        k = c.lower()
        ind = corner_indicators(view.truth, view.body_mps2[k], view.wheel_mps2[k], k)
        out.append({name: round(float(v), 8) for name, v in ind.items()})
    return out


def best_threshold(worn: Sequence[float], healthy: Sequence[float]) -> dict[str, Any]:
    """The single threshold (and side) that best separates `worn` from `healthy` values:
    maximum Youden J = detection rate - false-alarm rate (ties: fewer false alarms).
    'above' means "worn if value > threshold". Also the best detection rate with no false
    alarm at all. NaNs are dropped."""
    w = np.asarray([x for x in worn if np.isfinite(x)], dtype=float)
    h = np.asarray([x for x in healthy if np.isfinite(x)], dtype=float)
    if not w.size or not h.size:
        return {"threshold": None, "side": None, "detection": None, "false_alarm": None,
                "youden_j": None, "detection_at_zero_false_alarm": None,
                "worn": int(w.size), "healthy": int(h.size)}
    values = np.unique(np.concatenate([w, h]))
    cuts = np.concatenate(([values[0] - 1.0], 0.5 * (values[1:] + values[:-1]),
                           [values[-1] + 1.0]))
    best: tuple[float, float, float, float, str] | None = None
    zero_fa = 0.0
    for side in ("above", "below"):
        for t in cuts:
            tpr = float(np.mean(w > t)) if side == "above" else float(np.mean(w < t))
            fpr = float(np.mean(h > t)) if side == "above" else float(np.mean(h < t))
            j = tpr - fpr
            if best is None or (j, -fpr) > (best[0], -best[2]):
                best = (j, tpr, fpr, float(t), side)
            if fpr == 0.0:
                zero_fa = max(zero_fa, tpr)
    assert best is not None
    j, tpr, fpr, t, side = best
    return {"threshold": t, "side": side, "detection": round(tpr, 4),
            "false_alarm": round(fpr, 4), "youden_j": round(j, 4),
            "detection_at_zero_false_alarm": round(zero_fa, 4),
            "worn": int(w.size), "healthy": int(h.size)}


def evaluate(results: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Best threshold of every indicator over the corners of `results` (campaign dicts)."""
    worn: dict[str, list[float]] = {k: [] for k in INDICATORS}
    healthy: dict[str, list[float]] = {k: [] for k in INDICATORS}
    for r in results:
        for cm, ind in zip(r["metrics"]["corners"], r["indicators"], strict=True):
            h = cm["health_true"]
            dst = worn if h <= 0.75 + 1e-9 else healthy if h >= 0.9 - 1e-9 else None
            if dst is not None:
                for k in INDICATORS:
                    dst[k].append(ind[k])
    return {k: best_threshold(worn[k], healthy[k]) for k in INDICATORS}
