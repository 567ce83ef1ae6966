"""Figure of the ECU's health estimate per corner over log time (matplotlib, headless)."""

from __future__ import annotations

import math
from os import PathLike
from pathlib import Path

from tools.replay.engine import ReplayResult


def plot_health(result: ReplayResult, path: str | PathLike[str]) -> Path:
    """PNG of DAMPER_STATUS health (%) per corner; gaps where there is no valid estimate."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=110)
    for corner, series in sorted(result.timeline.items()):
        if corner not in result.corners:
            continue
        t = [p[0] for p in series]
        h = [math.nan if p[1] is None else p[1] for p in series]
        (line,) = ax.plot(t, h, label=corner, linewidth=1.2)
        confirmed = result.corners[corner].confirmed_at_s
        if confirmed is not None:
            ax.axvline(confirmed, color=line.get_color(), linestyle="--", linewidth=0.8)
    ax.set_xlabel("log time, s")
    ax.set_ylabel("damper health, %")
    ax.set_title(f"Damper health: {Path(result.stats.path).name}")
    ax.grid(True, alpha=0.3)
    if result.corners:
        ax.legend(loc="lower left")
    else:
        ax.text(0.5, 0.5, "no corner estimated", transform=ax.transAxes, ha="center")
    fig.tight_layout()
    out = Path(path)
    fig.savefig(out)
    plt.close(fig)
    return out
