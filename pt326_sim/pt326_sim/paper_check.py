"""Print how the simulated plant compares with the paper's step tests (section III, eq. 2).

    .venv/bin/python -m pt326_sim.paper_check [--seed N]

The staircase 0 -> 1 -> 2 -> 3 V, 60 s each at Ts = 0.1 s, read through eq. (1); for each step
the final temperature and a first-order fit y0 + K du (1 - exp(-t/tau)) from the step's start.
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.optimize import curve_fit

from pt326_sim.facts import (
    AMBIENT_TEMPERATURE,
    EQ2_MODELS,
    SAMPLE_TIME,
    STAIRCASE_INPUTS,
    STAIRCASE_STEP_TIME,
    STAIRCASE_TEMPERATURES,
)
from pt326_sim.plant import PAPER_CALIBRATION, PT326Plant

PAPER_ENDS = STAIRCASE_TEMPERATURES[1:]
EQ2 = EQ2_MODELS


def staircase(seed: int = 0, ts: float = SAMPLE_TIME, seconds: float = STAIRCASE_STEP_TIME):
    plant, cal = PT326Plant(seed=seed), np.poly1d(PAPER_CALIBRATION)
    n = int(round(seconds / ts))
    out = []
    for u in STAIRCASE_INPUTS:
        plant.set_input(u)
        seg = []
        for _ in range(n):
            seg.append(cal(plant.measure()))
            plant.step(ts)
        out.append(np.array(seg))
    return out


def first_order_fit(y: np.ndarray, y0: float, ts: float = SAMPLE_TIME) -> tuple[float, float]:
    t = np.arange(len(y)) * ts
    (k, tau), _ = curve_fit(lambda t, k, tau: y0 + k * (1 - np.exp(-t / tau)), t, y,
                            p0=(10.0, 10.0))
    return float(k), float(tau)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    steps = staircase(args.seed)
    print(f"start {steps[0].mean():.2f} degC (paper {AMBIENT_TEMPERATURE})")
    print("step    end degC (paper)   K degC/V (eq. 2)   tau s (eq. 2)")
    for i in range(1, 4):
        k, tau = first_order_fit(steps[i], steps[i - 1][-20:].mean())
        print(f"{i - 1}->{i} V   {steps[i][-10:].mean():6.2f} ({PAPER_ENDS[i - 1]})"
              f"      {k:6.2f} ({EQ2[i - 1][0]})      {tau:6.2f} ({EQ2[i - 1][1]})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
