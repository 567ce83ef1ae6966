"""A second, independent quarter-car simulator that writes accelerometer CSV files.

Written from the thesis (Chalmers 2020, Tables 3.1-3.2) without importing `plant/`, so the
ECU can be checked on data its own plant did not make:

- integration: classical fixed-step RK4 at 2 kHz (numba), states body/wheel position and
  velocity, two road-filter states per corner;
- road: ISO 8608 (waviness 2) as integrated white noise in the time domain (a Wiener
  process with a 0.01 cycles/m low cut), enveloped by the tyre contact patch (first-order
  low-pass at 1/0.3 cycles/m). `plant/road.py` uses a sum of harmonics instead;
- damper: the thesis force-velocity table times health, linear between points, the last
  segment extrapolated; strut friction with a tanh law of width 10 mm/s (the ECU's model
  assumes 5 mm/s); the thesis's two-stage jounce bumper (contact at 27 mm compression
  from the design position, soft to 70 mm, hard beyond) and a rebound stop at 80 mm; a
  tyre that can lift off; a rigid top mount;
- sensors: specific force (+9.81 m/s^2 at rest), a sensitivity error (0 unless given), a
  constant bias, white noise, a 2-pole 150 Hz Butterworth low-pass, output at 500 Hz (so
  `shockbench import-csv` resamples).

Load is honoured physically: the spring carries the design load (front 566 kg) at the design
position, so another load settles lower or higher, closer to or further from the stop (the
first seconds of `settle_s`, never written, take up the rest of the static deflection).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np
from scipy import signal

from tools.csv_import import MeasuredData  # the CSV reader's data class only; no plant

G_MPS2 = 9.80665
# Thesis Table 3.1 (front corner) and Table 3.2 (nominal damper)
MS_DESIGN_KG = 566.0
MU_KG = 54.0
KS_N_PER_M = 28_000.0
# rear corner: not in the thesis; the design values of the ECU's vehicle data sheet
REAR_MS_DESIGN_KG = 480.0
REAR_KS_N_PER_M = 26_000.0
REAR_MU_KG = 50.0
KT_N_PER_M = 160_000.0
CT_NS_PER_M = 100.0
TABLE_V_MPS = np.array([0.0, 0.05, 0.1, 0.3, 0.6, 1.0, 1.2, 1.5])
TABLE_REBOUND_N = np.array([0.0, 421, 735, 1303, 1649, 2127, 2362, 2744])
TABLE_COMPRESSION_N = np.array([0.0, 284, 343, 461, 627, 862, 1000, 1196])
# ISO 8608 Table 1, geometric mean of each class, Gd(n0 = 0.1 cycles/m)
ISO8608_GD_N0_M3 = {"A": 16e-6, "B": 64e-6, "C": 256e-6, "D": 1024e-6}
N0_CPM = 0.1
N_LOW_CPM = 0.01
ENVELOPE_LENGTH_M = 0.3
SIM_RATE_HZ = 2000
OUT_RATE_HZ = 500


@dataclass(frozen=True)
class Corner:
    """One suspension corner; `load_kg` is its sprung load, the design load by default."""

    health: float = 1.0
    load_kg: float = MS_DESIGN_KG
    ms_design_kg: float = MS_DESIGN_KG
    ks_n_per_m: float = KS_N_PER_M
    mu_kg: float = MU_KG
    friction_n: float = 80.0
    body_bias_mps2: float = 0.15
    wheel_bias_mps2: float = -0.10
    noise_rms_mps2: float = 0.03
    body_scale_error: float = 0.0  # reading = (1 + scale error) * specific force + bias
    wheel_scale_error: float = 0.0


def rear_corner(health: float = 1.0, load_kg: float = REAR_MS_DESIGN_KG,
                **kw: float) -> Corner:
    return Corner(health=health, load_kg=load_kg, ms_design_kg=REAR_MS_DESIGN_KG,
                  ks_n_per_m=REAR_KS_N_PER_M, mu_kg=REAR_MU_KG, **kw)


@dataclass(frozen=True)
class Drive:
    road_class: str = "B"
    speed_kph: float = 70.0
    duration_s: float = 300.0
    settle_s: float = 20.0  # simulated, not written: the file starts while driving
    seed: int = 1
    # thesis 3.3: the jounce bumper touches at 27 mm compression, soft and linear up to
    # 70 mm, much stiffer beyond (stiffnesses not given there: chosen here)
    stop_gap_compression_m: float = 0.027
    stop_soft_end_m: float = 0.070
    stop_soft_k_n_per_m: float = 40_000.0
    stop_hard_k_n_per_m: float = 400_000.0
    stop_gap_rebound_m: float = 0.080
    stop_rebound_k_n_per_m: float = 150_000.0
    friction_width_mps: float = 0.010


@numba.njit(cache=True)
def _damper_force_n(v: float, health: float, tv: np.ndarray, fr: np.ndarray,
                    fc: np.ndarray) -> float:
    """Force resisting extension velocity v > 0 (rebound table) or compression (v < 0)."""
    a = abs(v)
    table = fr if v >= 0.0 else fc
    i = 1
    while i < tv.size - 1 and a > tv[i]:
        i += 1
    f = table[i - 1] + (table[i] - table[i - 1]) * (a - tv[i - 1]) / (tv[i] - tv[i - 1])
    return health * f if v >= 0.0 else -health * f


@numba.njit(cache=True)
def _deriv(s: np.ndarray, w: float, p: np.ndarray, tv: np.ndarray, fr: np.ndarray,
           fc: np.ndarray, out: np.ndarray) -> None:
    """s = [zs, vs, zu, vu, u (w=2 road), zr (enveloped road)]; p = parameters."""
    ms = p[0]
    health = p[1]
    fric = p[2]
    a_low = p[3]
    sigma = p[4]
    tau_env = p[5]
    gap_c = p[6]
    gap_r = p[7]
    k_soft = p[8]
    v_fric = p[9]
    soft_end = p[10]
    k_hard = p[11]
    k_reb = p[12]
    ms_design = p[13]
    ks = p[14]
    mu = p[15]
    x = s[0] - s[2]
    xd = s[1] - s[3]
    f_susp = (ms_design * G_MPS2 - ks * x
              - _damper_force_n(xd, health, tv, fr, fc) - fric * math.tanh(xd / v_fric))
    if x < -gap_c:
        f_susp += k_soft * (-gap_c - x)
        if x < -soft_end:
            f_susp += k_hard * (-soft_end - x)
    elif x > gap_r:
        f_susp -= k_reb * (x - gap_r)
    zr_dot = (s[4] - s[5]) / tau_env
    delta0 = (ms + mu) * G_MPS2 / KT_N_PER_M
    f_tyre = KT_N_PER_M * (s[5] - s[2] + delta0) + CT_NS_PER_M * (zr_dot - s[3])
    if f_tyre < 0.0:
        f_tyre = 0.0
    out[0] = s[1]
    out[1] = f_susp / ms - G_MPS2
    out[2] = s[3]
    out[3] = (f_tyre - f_susp) / mu - G_MPS2
    out[4] = -a_low * s[4] + sigma * w
    out[5] = zr_dot


@numba.njit(cache=True)
def _integrate(s: np.ndarray, p: np.ndarray, noise: np.ndarray, dt: float, tv: np.ndarray,
               fr: np.ndarray, fc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                        np.ndarray]:
    """RK4; the road's white noise is held over each step. Returns per step the body and
    wheel accelerations, the enveloped road height and the suspension travel."""
    n = noise.size
    acc_body = np.empty(n)
    acc_wheel = np.empty(n)
    road = np.empty(n)
    travel = np.empty(n)
    k1 = np.empty(6)
    k2 = np.empty(6)
    k3 = np.empty(6)
    k4 = np.empty(6)
    tmp = np.empty(6)
    for i in range(n):
        w = noise[i]
        _deriv(s, w, p, tv, fr, fc, k1)
        for j in range(6):
            tmp[j] = s[j] + 0.5 * dt * k1[j]
        _deriv(tmp, w, p, tv, fr, fc, k2)
        for j in range(6):
            tmp[j] = s[j] + 0.5 * dt * k2[j]
        _deriv(tmp, w, p, tv, fr, fc, k3)
        for j in range(6):
            tmp[j] = s[j] + dt * k3[j]
        _deriv(tmp, w, p, tv, fr, fc, k4)
        for j in range(6):
            s[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        _deriv(s, w, p, tv, fr, fc, k1)
        acc_body[i] = k1[1]
        acc_wheel[i] = k1[3]
        road[i] = s[5]
        travel[i] = s[0] - s[2]
    return acc_body, acc_wheel, road, travel


def road_sigma(road_class: str, speed_mps: float) -> float:
    """Intensity of the white noise whose integral has the ISO 8608 one-sided PSD.

    Gd(n) = Gd(n0) (n0/n)^2 over distance is G(f) = Gd(n0) n0^2 v / f^2 in time; the
    integral of white noise of intensity sigma^2 has G(f) = sigma^2 / (2 pi^2 f^2)."""
    return math.sqrt(2.0 * math.pi**2 * ISO8608_GD_N0_M3[road_class] * N0_CPM**2 * speed_mps)


def parameters(corner: Corner, drive: Drive) -> np.ndarray:
    """The parameter vector of `_deriv`."""
    v_mps = drive.speed_kph / 3.6
    return np.array([
        corner.load_kg, corner.health, corner.friction_n, 2 * math.pi * N_LOW_CPM * v_mps,
        road_sigma(drive.road_class, v_mps), ENVELOPE_LENGTH_M / (2 * math.pi * v_mps),
        drive.stop_gap_compression_m, drive.stop_gap_rebound_m, drive.stop_soft_k_n_per_m,
        drive.friction_width_mps, drive.stop_soft_end_m, drive.stop_hard_k_n_per_m,
        drive.stop_rebound_k_n_per_m, corner.ms_design_kg, corner.ks_n_per_m, corner.mu_kg,
    ])


def simulate_corner(corner: Corner, drive: Drive, seed: int) -> dict[str, np.ndarray]:
    """At OUT_RATE_HZ: body and wheel accelerometer readings ("body", "wheel": m/s^2,
    specific force), and the truth: road height "road_m", suspension travel "travel_m"
    (extension positive, from the design position)."""
    if drive.road_class not in ISO8608_GD_N0_M3:
        raise ValueError(f"road class {drive.road_class!r} not in A-D")
    dt = 1.0 / SIM_RATE_HZ
    n_settle = int(round(drive.settle_s * SIM_RATE_HZ))
    n = int(round(drive.duration_s * SIM_RATE_HZ))
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal(n_settle + n) / math.sqrt(dt)
    p = parameters(corner, drive)
    x_static = (corner.ms_design_kg - corner.load_kg) * G_MPS2 / corner.ks_n_per_m
    zu0 = 0.0
    s = np.array([zu0 + x_static, 0.0, zu0, 0.0, 0.0, 0.0])
    acc_b, acc_w, road, travel = _integrate(s, p, noise, dt, TABLE_V_MPS, TABLE_REBOUND_N,
                              TABLE_COMPRESSION_N)
    sos = signal.butter(2, 150.0, fs=SIM_RATE_HZ, output="sos")
    step = SIM_RATE_HZ // OUT_RATE_HZ
    out = {"road_m": road[n_settle::step], "travel_m": travel[n_settle::step]}
    for name, acc, bias, scale in (
            ("body", acc_b, corner.body_bias_mps2, corner.body_scale_error),
            ("wheel", acc_w, corner.wheel_bias_mps2, corner.wheel_scale_error)):
        reading = (1.0 + scale) * signal.sosfilt(sos, acc + G_MPS2)[n_settle::step]
        reading = reading + bias + corner.noise_rms_mps2 * rng.standard_normal(reading.size)
        out[name] = reading
    return out


@dataclass
class DriveSignals:
    """A drive's accelerometer readings per corner (m/s^2) and its truth."""

    time_s: np.ndarray
    speed_kph: np.ndarray
    body_mps2: dict[str, np.ndarray]
    wheel_mps2: dict[str, np.ndarray]
    travel_m: dict[str, np.ndarray]


def simulate_drive(drive: Drive, corners: dict[str, Corner]) -> DriveSignals:
    """Every corner of `corners` (keys fl fr rl rr) on its own road; corner k gets the
    seed `drive.seed * 100 + k`."""
    body, wheel, travel = {}, {}, {}
    for k, (name, corner) in enumerate(corners.items()):
        sig = simulate_corner(corner, drive, seed=drive.seed * 100 + k)
        body[name], wheel[name], travel[name] = sig["body"], sig["wheel"], sig["travel_m"]
    n = next(iter(body.values())).size
    return DriveSignals(np.arange(n) / OUT_RATE_HZ, np.full(n, drive.speed_kph), body, wheel,
                        travel)


def measured(sig: DriveSignals) -> MeasuredData:
    """The drive as `shockbench import-csv` holds a CSV once read (no file in between)."""
    return MeasuredData(path="second_sim", time_s=sig.time_s, speed_kph=sig.speed_kph,
                        corners=tuple(sig.body_mps2), body_mps2=sig.body_mps2,
                        wheel_mps2=sig.wheel_mps2, rate_hz=float(OUT_RATE_HZ))


def write_csv(path: Path, drive: Drive, corners: dict[str, Corner]) -> None:
    """`time_s,speed_kph,body_<c>,wheel_<c>,...` as `shockbench import-csv` reads it."""
    sig = simulate_drive(drive, corners)
    columns: dict[str, np.ndarray] = {}
    for name in corners:
        columns[f"body_{name}"] = sig.body_mps2[name]
        columns[f"wheel_{name}"] = sig.wheel_mps2[name]
    table = np.column_stack([sig.time_s, sig.speed_kph, *columns.values()])
    header = ",".join(["time_s", "speed_kph", *columns])
    np.savetxt(path, table, delimiter=",", header=header, comments="", fmt="%.6f")
