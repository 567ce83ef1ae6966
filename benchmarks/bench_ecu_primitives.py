"""Per-call cost of the ECU platform primitives on this PC (Python), printed as figures:
biquad cascade per sample and stage, plausibility bank and DTC manager per 5 ms tick.

Run: python benchmarks/bench_ecu_primitives.py
"""

from __future__ import annotations

import time

import numpy as np
from scipy import signal

from ecu.core.biquad import BiquadCascadeDf1Q31
from ecu.core.dtc import DtcManager, Report
from ecu.core.plausibility import PlausibilityBank
from ecu.filter_design import sos_to_q31

TICK_US = 5000.0  # one 200 Hz sample period


def _time_per_call(fn, n: int) -> float:  # type: ignore[no-untyped-def]
    t0 = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t0) / n * 1e6


def main() -> None:
    rng = np.random.default_rng(0)
    x = [int(v) << 14 for v in rng.integers(-4096, 4096, 20000)]
    sos = signal.butter(4, [0.5, 20.0], btype="band", fs=200.0, output="sos")
    f = BiquadCascadeDf1Q31(sos_to_q31(sos))
    us = _time_per_call(lambda k: f.process_q31(x[k]), len(x))
    stages = len(sos)
    print(f"biquad DF1 Q31, {stages} stages: {us:.2f} us/sample, {us / stages:.2f} us/stage; "
          f"{5 * stages} MACs/sample")

    body = [tuple(int(v) for v in r) for r in rng.integers(1500, 2600, (5000, 4))]
    wheel = [tuple(int(v) for v in r) for r in rng.integers(0, 4000, (5000, 4))]
    bank = PlausibilityBank()
    ok = (True, True, True, True)
    us_p = _time_per_call(lambda k: bank.step(body[k], wheel[k], ok), len(body))
    print(f"plausibility bank (4 corners, 8 monitors each): {us_p:.1f} us/tick "
          f"({100 * us_p / TICK_US:.2f} % of a 5 ms tick)")

    mgr = DtcManager()
    sens = bank.step(body[0], wheel[0], ok)
    damper = (int(Report.PREPASSED),) * 4
    load = (int(Report.PREPASSED),) * 4
    us_d = _time_per_call(lambda k: mgr.step(damper, sens, load), 5000)
    print(f"DTC manager (40 DTCs): {us_d:.1f} us/tick ({100 * us_d / TICK_US:.2f} % of a tick)")
    idle = ((0,) * 8,) * 4
    us_i = _time_per_call(lambda k: mgr.step((0,) * 4, idle, (0,) * 4), 5000)
    print(f"DTC manager, all NOT_COMPLETE: {us_i:.1f} us/tick")


if __name__ == "__main__":
    main()
