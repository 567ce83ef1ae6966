"""`shockbench figures`: the thesis's Figures 3.4, 3.6, 3.8-3.9 and 4.1-4.8 as PNG files.

The thesis set-up: one front quarter car (Table 3.1), the three dampers of Tables 3.2-3.4,
bumpstop on, no top mount and no strut friction (the thesis has neither), ISO 8608
roads D and E, 100 m of road.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from dbc import STANDARD_GRAVITY_MPS2
from tools.cli import CliError

if TYPE_CHECKING:
    from plant.sim import SimResult

DAMPERS = (("nominal", "nominal", "tab:red"), ("degraded20", "20 % degraded", "tab:green"),
           ("degraded30", "30 % degraded", "tab:blue"))
ROADS = ("D", "E")
ROAD_LENGTH_M = 100.0
G = STANDARD_GRAVITY_MPS2


def add_subparser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    p = subparsers.add_parser("figures", help="reproduce the thesis figures as PNG files",
                              description=__doc__)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--speed-kph", type=float, default=72.0,
                   help="speed of the time plots 4.1-4.6 (default 72: 100 m in 5 s)")
    p.add_argument("--fr-speed-kph", type=float, default=108.0,
                   help="speed of the frequency responses 4.7-4.8 (default 108, as the thesis)")
    p.add_argument("--seed", type=int, default=1, help="road seed (default 1)")
    p.set_defaults(run=run)
    return p


def _thesis_runs(road_class: str, kph: float, seed: int) -> dict[str, SimResult]:
    from plant.scenario import Scenario
    from plant.sim import run as simulate

    duration = ROAD_LENGTH_M / (kph / 3.6)
    duration = np.ceil(duration * 200) / 200
    out: dict[str, SimResult] = {}
    for table, _, _ in DAMPERS:
        sc = Scenario(road_class=road_class, speed_kph=kph, duration_s=float(duration),
                      seed=seed, model="quarter", corners=("fl",), damper_table=table,
                      topmount=False, friction_n=0.0, sensor="ideal")
        out[table] = simulate(sc)
    return out


def run(args: argparse.Namespace) -> int:
    if not (0 < args.speed_kph <= 250 and 0 < args.fr_speed_kph <= 250):
        raise CliError("speeds must be in (0, 250] km/h")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from plant import bumpstop, damper
    from plant.params import FRONT_CORNER

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise CliError(f"cannot create {out}: {err}") from err
    written: list[Path] = []

    def save(fig, name: str) -> None:
        path = out / name
        fig.tight_layout()
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    # Fig 3.4: force-velocity curves of the three dampers.
    v = np.linspace(-1.5, 1.5, 301)
    fig, ax = plt.subplots(figsize=(6, 4))
    for table, label, color in DAMPERS:
        ax.plot(v, damper.force_n(v, table), color=color, label=label)
    ax.set(xlabel="damper velocity (m/s), + rebound", ylabel="force (N)",
           title="Fig 3.4: damper force vs velocity (Tables 3.2-3.4)")
    ax.grid(True)
    ax.legend()
    save(fig, "fig3_4_damper_curves.png")

    # Fig 3.6: spring + bumpstop force vs compression from the static ride height.
    x = np.linspace(-0.02, 0.09, 551)
    spring = FRONT_CORNER.ms_kg * G + FRONT_CORNER.ks_n_per_m * x
    total = spring + bumpstop.static_force_n(x, FRONT_CORNER.bumpstop)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(1000 * x, spring, "--", label="spring")
    ax.plot(1000 * x, total, label="spring + bumpstop")
    for mm in (27, 70):
        ax.axvline(mm, color="grey", lw=0.8)
    ax.set(xlabel="compression from static ride height (mm)", ylabel="force (N)",
           title="Fig 3.6: spring + bumpstop")
    ax.grid(True)
    ax.legend()
    save(fig, "fig3_6_spring_bumpstop.png")

    runs = {r: _thesis_runs(r, args.speed_kph, args.seed) for r in ROADS}
    fr_runs = {r: _thesis_runs(r, args.fr_speed_kph, args.seed) for r in ROADS}

    # Figs 3.8-3.9: the 100 m road profiles.
    for num, road in zip((8, 9), ROADS, strict=True):
        res = runs[road]["nominal"]
        dist = res.time_s * args.speed_kph / 3.6
        fig, ax = plt.subplots(figsize=(7, 3))
        ax.plot(dist, res.truth["road_fl_m"])
        ax.set(xlabel="distance (m)", ylabel="elevation (m)",
               title=f"Fig 3.{num}: ISO 8608 road profile {road} (first 100 m under FL)")
        ax.grid(True)
        save(fig, f"fig3_{num}_road_{road}.png")

    # Figs 4.1-4.6: time histories for the three dampers.
    series = (("zs_fl_m", 0.0, "sprung mass position (m)", "position"),
              ("body_accel_fl_mps2", G, "sprung mass acceleration (m/s$^2$)", "body_accel"),
              ("wheel_accel_fl_mps2", G, "unsprung mass acceleration (m/s$^2$)", "wheel_accel"))
    fig_no = 1
    for key, offset, ylabel, stem in series:
        for road in ROADS:
            fig, ax = plt.subplots(figsize=(8, 3.5))
            for table, label, color in DAMPERS:
                res = runs[road][table]
                ax.plot(res.time_s, res.truth[key] - offset, color=color, lw=0.9, label=label)
            if key == "zs_fl_m":
                res = runs[road]["nominal"]
                ax.plot(res.time_s, res.truth["road_fl_m"], color="k", lw=0.6, ls=":",
                        label="road")
            ax.set(xlabel="time (s)", ylabel=ylabel,
                   title=f"Fig 4.{fig_no}: {ylabel.split(' (')[0]}, grade {road} road, "
                         f"{args.speed_kph:g} km/h")
            ax.grid(True)
            ax.legend(fontsize=8)
            save(fig, f"fig4_{fig_no}_{stem}_{road}.png")
            fig_no += 1

    # Figs 4.7-4.8: acceleration amplitude spectra (FFT of the 100 m run), log frequency.
    for fig_no, key, name in ((7, "body_accel_fl_mps2", "sprung"),
                              (8, "wheel_accel_fl_mps2", "unsprung")):
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, road in zip(axes, ROADS, strict=True):
            for table, label, color in DAMPERS:
                res = fr_runs[road][table]
                a = res.truth[key] - G
                n_fft = 8 * int(2 ** np.ceil(np.log2(a.size)))
                amp = 2 * np.abs(np.fft.rfft(a * np.hanning(a.size), n_fft)) / (0.5 * a.size)
                f = np.fft.rfftfreq(n_fft, 1 / 200)
                keep = (f >= 0.3) & (f <= 50)
                ax.loglog(f[keep], amp[keep], color=color, lw=0.9, label=label)
            ax.set(xlabel="frequency (Hz)", title=f"grade {road}, {args.fr_speed_kph:g} km/h")
            ax.grid(True, which="both", lw=0.3)
        axes[0].set_ylabel(f"{name} acceleration amplitude (m/s$^2$)")
        axes[0].legend(fontsize=8)
        fig.suptitle(f"Fig 4.{fig_no}: {name} mass acceleration frequency response")
        save(fig, f"fig4_{fig_no}_{name}_accel_spectrum.png")

    for p in written:
        print(p)
    return 0
