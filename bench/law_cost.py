"""The main job's law's cost per sample with the brake pulse on (form ``predictive``).

Each of the first ``--units`` units of family seed 0 runs the main job's profile in lock-step
with its own model (what commissioning identifies), the brake pulse on, noise seed 1; every
``update`` of the law is timed. A sample lasts 0.1 s: the figure that matters is the longest
update, a bang's end, when the law weighs its plans (``predictive_pi.py``); the median is a
PI sample. Prints the distribution and, per step of the plan, its calls and their cost
(``_shortest_pulse`` is also inside the others).

    .venv/bin/python bench/law_cost.py [--units 6]
"""

from __future__ import annotations

import argparse
import collections
import time

import numpy as np

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_control.control_loop import loop_parameters
from pt326_control.controllers import predictive_pi
from pt326_control.setpoint_profile import paper_experiment
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_identification.identification.heater_derived import predictive_parameters
from pt326_identification.identification.heater_model import model_of_plant
from pt326_sim.plant import PT326Plant
from pt326_sim.units import unit_family

import _common

#: the law's planning steps, timed apart (each call's wall time, ms)
PLANNING = ("_bang_settles_sooner", "_bang_end", "_next_end_settles_sooner", "_pulse_end",
            "_least_overshoot_pulse", "_shortest_pulse")


def _timed(cls, name: str, into: list) -> None:
    original = getattr(cls, name)

    def wrapper(self, *args, **kwargs):
        t0 = time.perf_counter()
        out = original(self, *args, **kwargs)
        into.append((time.perf_counter() - t0) * 1e3)
        return out
    setattr(cls, name, wrapper)


def run(units: int = 6) -> str:
    law = predictive_pi.PredictiveSwitchingPI
    updates: list[float] = []
    parts: dict[str, list[float]] = collections.defaultdict(list)
    _timed(law, "update", updates)
    for name in PLANNING:
        _timed(law, name, parts[name])
    schema = loop_parameters() + controllers.all_parameters()
    for unit in unit_family(20, 0)[:units]:
        values = {**schema.defaults(), **predictive_parameters(model_of_plant(unit)),
                  "form": "predictive", "brake_pulse": True}
        simulate(SimulatedBackend(PT326Plant(unit, seed=1)),
                 controllers.make_controller("predictive", values), paper_experiment())
    t = np.asarray(updates)
    lines = [f"{len(t)} updates on {units} units: median {np.median(t):.3f} ms, p99 "
             f"{np.percentile(t, 99):.2f} ms, max {t.max():.2f} ms; over 20 ms: "
             f"{int((t > 20).sum())}, over 50 ms: {int((t > 50).sum())} (a sample is 100 ms)",
             "", "| step of the plan | calls | mean ms | max ms |", "|---|---|---|---|"]
    for name in PLANNING:
        v = np.asarray(parts[name]) if parts[name] else np.zeros(1)
        lines.append(f"| `{name}` | {len(parts[name])} | {v.mean():.3f} | {v.max():.2f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--units", type=int, default=6, help="units of family seed 0, 1..20 "
                   "(default 6)")
    args = p.parse_args(argv)
    if not 1 <= args.units <= 20:
        p.error(f"--units must be within 1..20, got {args.units}")
    print(run(args.units))
    print(f"\nload average {_common.load_average()[0]:.2f}. {_common.LOAD_NOTE}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
