"""Runs a scenario: road and speed in, accelerometer and ride-height counts and ground truth out.

No bus inside: `plant.frames` turns a SimResult into CAN frames.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit

from dbc import ACCEL_LSB_MPS2
from plant import corner as cn
from plant import damper, model_full, model_quarter, road, speed
from plant.integrate import MODEL_FULL, MODEL_QUARTER, accelerations, new_solver_state, rk4_chunk
from plant.params import GRAVITY_MPS2, FrictionParams, VehicleParams, to_jsonable
from plant.ride_height import SEED_TAG as RIDE_SEED_TAG
from plant.ride_height import RideHeightSensor, RideHeightSpec
from plant.scenario import BUS_RATE_HZ, CORNERS, ROAD_FLAT, Scenario
from plant.sensor import Accelerometer, AccelSpec

SIDE_OF = {"fl": "left", "fr": "right", "rl": "left", "rr": "right"}
RUN_CHUNK_S = 30.0  # run() integrates in chunks of this length to bound memory


@dataclass
class SimResult:
    """Sensor samples at the bus rate, with the ground truth that produced them."""

    time_s: np.ndarray
    speed_kph: np.ndarray
    corners: tuple[str, ...]
    body_raw: dict[str, np.ndarray]
    wheel_raw: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    params: dict[str, Any]
    # RIDE_HEIGHT raw per corner: int16 counts of 0.05 mm (+ = compressed from the design ride
    # height), one per 200 Hz tick (the frames carry every 4th); {} = no ride-height sensor.
    ride_raw: dict[str, np.ndarray] = field(default_factory=dict)
    body_mps2: dict[str, np.ndarray] = field(init=False)
    wheel_mps2: dict[str, np.ndarray] = field(init=False)

    def __post_init__(self) -> None:
        self.body_mps2 = {c: v * ACCEL_LSB_MPS2 for c, v in self.body_raw.items()}
        self.wheel_mps2 = {c: v * ACCEL_LSB_MPS2 for c, v in self.wheel_raw.items()}

    @property
    def sample_rate_hz(self) -> int:
        return BUS_RATE_HZ


def concat(results: list[SimResult]) -> SimResult:
    """One SimResult from consecutive chunks of the same run."""
    if not results:
        raise ValueError("nothing to concatenate")
    first = results[0]

    def cat(get: Any) -> dict[str, np.ndarray]:
        return {k: np.concatenate([get(r)[k] for r in results]) for k in get(first)}

    return SimResult(
        time_s=np.concatenate([r.time_s for r in results]),
        speed_kph=np.concatenate([r.speed_kph for r in results]),
        corners=first.corners,
        body_raw=cat(lambda r: r.body_raw),
        wheel_raw=cat(lambda r: r.wheel_raw),
        truth=cat(lambda r: r.truth),
        params=first.params,
        ride_raw=cat(lambda r: r.ride_raw),
    )


def vehicle_geometry(sc: Scenario) -> dict[str, Any]:
    """Body mass, inertias and strut-top positions relative to the centre of gravity."""
    v: VehicleParams = sc.vehicle
    m = np.array(corner_loads_kg(sc))
    # Positions from the rear axle centre line: x forward, y left.
    x_abs = np.array([v.wheelbase_m, v.wheelbase_m, 0.0, 0.0])
    y_abs = np.array([v.track_front_m, -v.track_front_m, v.track_rear_m, -v.track_rear_m]) / 2
    mass = float(m.sum())
    x = x_abs - float(m @ x_abs) / mass
    y = y_abs - float(m @ y_abs) / mass
    iyy = v.pitch_dynamic_index * float(m @ x**2)
    ixx = v.roll_inertia_ratio * float(m @ y**2)
    return {"mass_kg": mass, "iyy_kg_m2": iyy, "ixx_kg_m2": ixx,
            "x_m": x.tolist(), "y_m": y.tolist()}


@njit(cache=True, nogil=True, error_model="numpy")
def road_input(z, slope, dx, dist, offset, v, zr, vr, col):
    """zr[:, col], vr[:, col] = elevation and slope * v at x = dist + offset (uniform grid)."""
    n_last = z.shape[0] - 1
    for k in range(dist.shape[0]):
        s = (dist[k] + offset) / dx
        j = int(np.floor(s))
        if j >= n_last:
            j = n_last - 1
        if j < 0:
            j = 0
        w = s - j
        zr[k, col] = z[j] + w * (z[j + 1] - z[j])
        vr[k, col] = (slope[j] + w * (slope[j + 1] - slope[j])) * v[k]


def corner_loads_kg(sc: Scenario) -> tuple[float, ...]:
    design = (sc.front.ms_kg, sc.front.ms_kg, sc.rear.ms_kg, sc.rear.ms_kg)
    return design if sc.load_kg is None else sc.load_kg


class Simulator:
    """The state of one run, advanced chunk by chunk (see iter_chunks)."""

    def __init__(self, sc: Scenario) -> None:
        self.sc = sc
        self.full = sc.model == "full"
        self.model = MODEL_FULL if self.full else MODEL_QUARTER
        self.sim_corners = CORNERS if self.full else sc.corners
        self.out_corners = sc.corners
        self.out_idx = [self.sim_corners.index(c) for c in self.out_corners]
        self.decim = int(round(1.0 / (sc.dt_s * BUS_RATE_HZ)))
        loads = corner_loads_kg(sc)
        friction = FrictionParams(sc.friction_n, sc.friction_smoothing_mps)
        topmount = sc.topmount_params if sc.topmount else None
        rows, vels, forces = [], [], []
        for c in self.sim_corners:
            i = CORNERS.index(c)
            cp = sc.front if c[0] == "f" else sc.rear
            rows.append(cn.pack(cp, loads[i], topmount, friction, sc.bumpstop))
            if sc.damper_linear_ns_per_m is not None:
                vel, force = damper.linear_curve_arrays(sc.damper_linear_ns_per_m)
                force = force * sc.health[i]
            else:
                vel, force = damper.curve_arrays(sc.damper_table, sc.health[i])
            vels.append(vel)
            forces.append(force)
        self.params = np.ascontiguousarray(np.array(rows))
        self.vel = np.ascontiguousarray(np.array(vels))
        self.force = np.ascontiguousarray(np.array(forces))
        self.curve_slope = damper.curve_slopes(self.vel, self.force)
        self.u_guess, self.seg = new_solver_state(len(self.sim_corners))
        self.geom = np.zeros(model_full.N_GEOM)
        self.geometry = vehicle_geometry(sc)
        g = self.geometry
        self.geom[model_full.G_MASS] = g["mass_kg"]
        self.geom[model_full.G_IYY] = g["iyy_kg_m2"]
        self.geom[model_full.G_IXX] = g["ixx_kg_m2"]
        self.geom[model_full.G_X0:model_full.G_X0 + 4] = g["x_m"]
        self.geom[model_full.G_Y0:model_full.G_Y0 + 4] = g["y_m"]
        self.geom[model_full.G_ARB_F] = sc.vehicle.arb_front_n_per_m
        self.geom[model_full.G_ARB_R] = sc.vehicle.arb_rear_n_per_m

        self.profile = (speed.parse_speed_profile(sc.speed_profile) if sc.speed_profile
                        else speed.constant(sc.speed_kph))
        self.track = self._make_track()
        self.x_offset = np.array([sc.vehicle.wheelbase_m if c[0] == "f" else 0.0
                                  for c in self.sim_corners])
        self.slope = {s: np.gradient(self.track.side_m(s), self.track.dx_m)
                      for s in ("left", "right")}

        zr0, _ = self._road(np.zeros(1))
        self.y = self._static_state(zr0[0])
        flat = self._static_state(np.zeros(len(self.sim_corners)))
        self.ref_zs, self.ref_zu = self._corner_heights(flat)
        if sc.initial_body_offset_m:
            self._lift_body(sc.initial_body_offset_m)

        # One independent stream per sensor (noise) and per sensor part (bias, scale),
        # fixed by seed and position, so chunking and the set of corners change nothing.
        self.sensors: dict[str, tuple[Accelerometer, Accelerometer]] = {}
        self.sensor_specs: dict[str, Any] = {}
        for c in self.out_corners:
            pair = []
            for k, where in enumerate(("body", "wheel")):
                key = [sc.seed, 0x5E45, CORNERS.index(c), k]
                spec = (AccelSpec.ideal() if sc.sensor == "ideal"
                        else AccelSpec.mems(np.random.default_rng(key + [0]),
                                            scale_trimmed=sc.sensor == "mems-trimmed"))
                self.sensor_specs[f"{where}_{c}"] = spec.to_params()
                pair.append(Accelerometer(spec, BUS_RATE_HZ, np.random.default_rng(key + [1])))
            self.sensors[c] = (pair[0], pair[1])
        # Ride-height sensors: streams of their own (seed, RIDE_SEED_TAG, corner, part), so
        # having them or not leaves every accelerometer output bit-identical.
        self.ride_sensors: dict[str, RideHeightSensor] = {}
        self.ride_specs: dict[str, Any] = {}
        if sc.ride_height_sensors:
            for c in self.out_corners:
                key = [sc.seed, RIDE_SEED_TAG, CORNERS.index(c)]
                ride_spec = (sc.ride_height_spec if sc.ride_height_spec is not None
                             else RideHeightSpec.nominal(np.random.default_rng(key + [0])))
                self.ride_specs[c] = ride_spec.to_params()
                self.ride_sensors[c] = RideHeightSensor(ride_spec, BUS_RATE_HZ,
                                                        np.random.default_rng(key + [1]))
        self.step = 0  # integration steps done

    # --- set-up -------------------------------------------------------------------------
    def _make_track(self) -> road.RoadTrack:
        sc = self.sc
        length = float(self.profile.distance_m(sc.duration_s)) + sc.vehicle.wheelbase_m + 2.0
        if sc.track is not None:
            track = sc.track
        elif sc.road_class == ROAD_FLAT:
            n = int(math.ceil(length / sc.road_dx_m)) + 1
            track = road.RoadTrack(sc.road_dx_m, np.zeros(n), np.zeros(n))
        else:
            track = road.generate_track(sc.road_class, max(length, 10.0), sc.seed, sc.road_dx_m)
        for e in sc.events:
            if e.kind == "pothole":
                track = road.with_pothole(track, e.x_m, e.size_m, e.length_m, e.side)
            else:
                track = road.with_speed_bump(track, e.x_m, e.size_m, e.length_m)
        return track

    def _road(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Road elevation and rate under each simulated wheel at times t_s: (n, nc).

        Elevation is the track's linear interpolation (as RoadTrack.elevation_m), rate the
        track slope times the speed; both evaluated on the uniform grid without the GIL.
        """
        dist = np.ascontiguousarray(self.profile.distance_m(t_s), dtype=np.float64)
        v = np.ascontiguousarray(self.profile.speed_mps(t_s), dtype=np.float64)
        x_max = float(dist[-1]) + float(self.x_offset.max()) if dist.size else 0.0
        if x_max > self.track.length_m + 1e-9 * self.track.dx_m:
            raise ValueError(f"road position {x_max:.3f} m is beyond the end of the track "
                             f"({self.track.length_m:.3f} m)")
        nc = len(self.sim_corners)
        zr = np.empty((t_s.size, nc))
        vr = np.empty((t_s.size, nc))
        for i, c in enumerate(self.sim_corners):
            side = SIDE_OF[c]
            road_input(self.track.side_m(side), self.slope[side], self.track.dx_m, dist,
                       self.x_offset[i], v, zr, vr, i)
        return zr, vr

    def _state(self, q: np.ndarray) -> np.ndarray:
        """Full state at rest from positions q (body dofs then wheel heights)."""
        nc = len(self.sim_corners)
        if self.full:
            y = np.zeros(model_full.N_BODY + model_full.N_STATE_PER_CORNER * 4)
            y[0], y[2], y[4] = q[0], q[1], q[2]
            for i in range(4):
                o = model_full.N_BODY + model_full.N_STATE_PER_CORNER * i
                y[o] = q[3 + i]
                y[o + 2] = q[0] + self.geom[model_full.G_X0 + i] * q[1] \
                    + self.geom[model_full.G_Y0 + i] * q[2]
            return y
        y = np.zeros(model_quarter.N_STATE_PER_CORNER * nc)
        for i in range(nc):
            o = model_quarter.N_STATE_PER_CORNER * i
            y[o] = q[i]
            y[o + 2] = q[nc + i]
            y[o + 4] = q[i]
        return y

    def _static_state(self, zr: np.ndarray) -> np.ndarray:
        """Equilibrium at rest on road heights zr (spring and tyre preloads balance gravity)."""
        nc = len(self.sim_corners)
        n_body = 3 if self.full else nc
        vr = np.zeros(nc)

        def residual(q: np.ndarray) -> np.ndarray:
            # All body-corner and wheel accelerations vanish iff the body's heave, pitch
            # and roll accelerations and the wheels' do.
            acc, _ = accelerations(self.model, self._state(q), self.params, self.vel,
                                   self.force, self.curve_slope, self.geom, zr, vr)
            return acc.ravel()

        q0 = np.zeros(n_body + nc)
        if self.full:
            q0[0] = float(np.mean(zr))
        else:
            q0[:nc] = zr
        q0[n_body:] = zr
        q = q0
        # Newton with a finite-difference Jacobian: the statics are linear unless a
        # bumpstop or the tyre lift-off is engaged, so this converges in a few steps.
        for _ in range(50):
            r = residual(q)
            if np.max(np.abs(r)) < 1e-9:
                return self._state(q)
            jac = np.empty((r.size, q.size))
            for k in range(q.size):
                dq = np.zeros(q.size)
                dq[k] = 1e-7
                jac[:, k] = (residual(q + dq) - r) / 1e-7
            q = q - np.linalg.lstsq(jac, r, rcond=None)[0]
        raise ValueError("no static equilibrium for this load and road start "
                         f"(residual {np.max(np.abs(residual(q))):.3g} m/s^2)")

    def _corner_heights(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nc = len(self.sim_corners)
        _, aux = accelerations(self.model, y, self.params, self.vel, self.force,
                               self.curve_slope, self.geom, np.zeros(nc), np.zeros(nc))
        return aux[:, cn.A_ZS].copy(), aux[:, cn.A_ZU].copy()

    def _lift_body(self, dz: float) -> None:
        if self.full:
            self.y[0] += dz
            for i in range(4):
                self.y[model_full.N_BODY + model_full.N_STATE_PER_CORNER * i + 2] += dz
        else:
            for i in range(len(self.sim_corners)):
                o = model_quarter.N_STATE_PER_CORNER * i
                self.y[o] += dz
                self.y[o + 4] += dz

    # --- running ------------------------------------------------------------------------
    def advance(self, n_out: int) -> SimResult:
        """Integrate n_out bus samples further and read the sensors."""
        sc = self.sc
        n = n_out * self.decim
        dt = sc.dt_s
        t_half = (2 * self.step + np.arange(2 * n + 1)) * (0.5 * dt)
        zr, vr = self._road(t_half)
        nc = len(self.sim_corners)
        acc = np.empty((n, nc, 2))
        truth = np.empty((n_out, nc, cn.N_AUX))
        rk4_chunk(self.model, self.y, self.params, self.vel, self.force, self.curve_slope,
                  self.geom, np.ascontiguousarray(zr), np.ascontiguousarray(vr), dt,
                  self.decim, acc, truth, self.u_guess, self.seg)
        if not np.all(np.isfinite(self.y)):
            raise FloatingPointError("integration diverged (non-finite state)")
        k0 = self.step // self.decim
        self.step += n
        time_s = (k0 + np.arange(n_out)) / BUS_RATE_HZ
        body_raw, wheel_raw, ride_raw, tr = {}, {}, {}, {}
        rate = sc.input_rate_hz
        for j, c in enumerate(self.out_corners):
            i = self.out_idx[j]
            sb, sw = self.sensors[c]
            body_raw[c] = sb.read(acc[:, i, 0] + GRAVITY_MPS2, rate)
            wheel_raw[c] = sw.read(acc[:, i, 1] + GRAVITY_MPS2, rate)
            a = truth[:, i, :]
            tr[f"road_{c}_m"] = a[:, cn.A_ZR]
            tr[f"zs_{c}_m"] = a[:, cn.A_ZS] - self.ref_zs[i]
            tr[f"zu_{c}_m"] = a[:, cn.A_ZU] - self.ref_zu[i]
            # Suspension compression from the design ride height: the model's heights are
            # relative to the design configuration (plant.corner), where the spring carries
            # the design load at zero deflection, so zu - zs is it (not zu_m - zs_m above,
            # which are relative to this car's own rest position).
            travel = a[:, cn.A_ZU] - a[:, cn.A_ZS]
            tr[f"travel_{c}_m"] = travel
            if c in self.ride_sensors:
                ride_raw[c] = self.ride_sensors[c].read(travel * 1000.0)
            tr[f"vs_{c}_mps"] = a[:, cn.A_VS]
            tr[f"vu_{c}_mps"] = a[:, cn.A_VU]
            tr[f"body_accel_{c}_mps2"] = a[:, cn.A_ACC_S] + GRAVITY_MPS2
            tr[f"wheel_accel_{c}_mps2"] = a[:, cn.A_ACC_U] + GRAVITY_MPS2
            tr[f"damper_force_{c}_n"] = a[:, cn.A_FD]
            tr[f"damper_velocity_{c}_mps"] = a[:, cn.A_U]
            tr[f"spring_force_{c}_n"] = a[:, cn.A_FS]
            tr[f"bumpstop_force_{c}_n"] = a[:, cn.A_FB]
            tr[f"tyre_force_{c}_n"] = a[:, cn.A_FT]
            tr[f"node_{c}_m"] = a[:, cn.A_ZN] - self.ref_zs[i]
            tr[f"energy_dissipated_{c}_j"] = a[:, cn.A_E]
            tr[f"health_{c}"] = np.full(n_out, sc.health_of(c))
        return SimResult(time_s=time_s, speed_kph=self.profile.speed_kph(time_s),
                         corners=self.out_corners, body_raw=body_raw, wheel_raw=wheel_raw,
                         truth=tr, params=self.describe(), ride_raw=ride_raw)

    def describe(self) -> dict[str, Any]:
        sc = self.sc
        loads = corner_loads_kg(sc)
        return {
            "scenario": sc.to_params(),
            "corners_simulated": list(self.sim_corners),
            "corner_loads_kg": dict(zip([c.upper() for c in CORNERS], loads, strict=True)),
            "geometry": self.geometry if self.full else None,
            "damper_curves": {c.upper(): {"velocity_mps": self.vel[i].tolist(),
                                          "force_n": self.force[i].tolist()}
                              for i, c in enumerate(self.sim_corners)},
            "integrator": {"method": "rk4", "dt_s": sc.dt_s, "input_rate_hz": sc.input_rate_hz,
                           "output_rate_hz": BUS_RATE_HZ},
            "sensors": self.sensor_specs,
            "ride_height_sensors": {c.upper(): p for c, p in self.ride_specs.items()} or None,
            "gravity_mps2": GRAVITY_MPS2,
            "track": {"dx_m": self.track.dx_m, "length_m": self.track.length_m,
                      "rear_axle_start_x_m": 0.0,
                      "front_axle_start_x_m": sc.vehicle.wheelbase_m},
            "speed_profile": self.profile.label or f"const:{sc.speed_kph:g}",
            "params_version": 1,
            "friction": to_jsonable(FrictionParams(sc.friction_n, sc.friction_smoothing_mps)),
        }


def iter_chunks(scenario: Scenario, chunk_s: float) -> Iterator[SimResult]:
    """The run of `scenario` in consecutive chunks of chunk_s (the last may be shorter)."""
    per_chunk = int(round(chunk_s * BUS_RATE_HZ))
    if per_chunk < 1:
        raise ValueError(f"chunk_s must be at least one sample (5 ms), got {chunk_s}")
    sim = Simulator(scenario)
    left = scenario.n_samples
    while left > 0:
        n = min(per_chunk, left)
        yield sim.advance(n)
        left -= n


def run(scenario: Scenario) -> SimResult:
    """Simulate the whole scenario."""
    return concat(list(iter_chunks(scenario, RUN_CHUNK_S)))
