"""What the identified model alone does for the main job's law, before any tuning.

For each named plant (``pt326_sim.units``): commission's identification experiment and fit
on the simulated bench (noise seed 0), then the main job (params/pt326.yaml's law, form
``predictive``, the paper's gains) run twice on the same plant with another noise seed (1):
with the shipped plant model (the paper's eq. 2 and staircase) and with the identified one
(``heater_derived.predictive_parameters``: feedforward map, ``model_time_constants``,
``sensor_lag``, ``transport_delay``); per step, rise / 2 % settling as multiples of the
minimum-time bound (``bench/minimum_time_bound.py``) and the overshoot, over noise seeds
1..``--seeds``: per step, in how many seeds every goal is met. Issue 20's goals: rise <=
1.1x, settling <= 1.25x, overshoot <= 1 %, in at least 9 of 10 seeds. ``--family N``: also
N random units of the family (their bound is computed here, about a minute each). No gain
is tuned here (that is the commissioning's tuning phase, still to come): this isolates what
the model is worth.

    .venv/bin/python bench/commissioning_quality.py [--bound-cache FILE] [--seeds 10]
        [--family N]
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import fields
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from commissioning_accuracy import TS
from control_quality import bounds, make, metrics, misses, with_ratios
from minimum_time_bound import minimum_time_response

from pt326_control.closed_loop import simulate
from pt326_control.setpoint_profile import SetpointProfile, paper_experiment
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_identification.commissioning.experiment import run_identification_experiment
from pt326_identification.commissioning.open_loop import run_schedule
from pt326_identification.identification.heater_derived import predictive_parameters
from pt326_sim.plant import PT326Plant
from pt326_sim.units import NAMED_UNITS, unit_family

import _common  # noqa: F401  (the packages on the path)

RUN_SEED = 1


def identified(unit) -> dict:
    backend = SimulatedBackend(PT326Plant(unit, seed=0))

    def run(levels, durations):
        r = run_schedule(backend, SetpointProfile.from_steps(levels, durations), TS)
        return r.applied, r.temperature

    e = run_identification_experiment(run, unit.ambient_temperature)
    values = predictive_parameters(e.fit.model)
    values.pop("use_feedforward")
    return values


def cells(rows) -> str:
    return " | ".join(f"x{m['rise_ratio'] or 0:.2f} / x{m['settling_ratio'] or 0:.2f} / "
                      f"{m['overshoot_pct'] or 0:.2f} %" for m in rows)


def step_misses(m) -> bool:
    return bool(misses([m]))


def seeds_row(unit, changes, bound, seeds) -> dict:
    """Over the noise seeds: per step, the seeds meeting every goal; the worst ratios."""
    met = None
    worst = {"settling": 0.0, "overshoot": 0.0, "rise": 0.0}
    for seed in seeds:
        run = simulate(SimulatedBackend(PT326Plant(unit, seed=seed)), make("ours", **changes),
                       PROFILE)
        rows = with_ratios(metrics(run, PROFILE), bound)
        ok = [not step_misses(m) for m in rows]
        met = ok if met is None else [a + b for a, b in zip(met, ok)]
        for m in rows:
            worst["settling"] = max(worst["settling"], m["settling_ratio"] or math.inf)
            worst["rise"] = max(worst["rise"], m["rise_ratio"] or math.inf)
            worst["overshoot"] = max(worst["overshoot"], m["overshoot_pct"] or 0.0)
    return {"met": met, **worst}


PROFILE = paper_experiment()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--bound-cache", type=Path)
    p.add_argument("--seeds", type=int, default=10, help="noise seeds 1..N (default 10)")
    p.add_argument("--family", type=int, default=0, help="also this many random units")
    args = p.parse_args(argv)
    bound = bounds(PROFILE, args.bound_cache)
    units = [(u.key, u.params, bound[u.label]) for u in NAMED_UNITS]
    for i, unit in enumerate(unit_family(args.family, 0)):
        overrides = {f.name: getattr(unit, f.name) for f in fields(unit)
                     if f.name not in ("noise_base", "noise_per_degree")}  # the bound's: off
        units.append((f"unit {i + 1}", unit, [s.as_dict() for s in
                                              minimum_time_response(overrides, PROFILE)["steps"]]))
    seeds = range(1, args.seeds + 1)
    lines = [f"| plant | model | seeds (of {args.seeds}) meeting every goal, per step | "
             "steps in >= 90 % of seeds | worst rise x | worst settling x | worst overshoot % |",
             "|---|---|---|---|---|---|---|"]
    for key, unit, unit_bound in units:
        for name, changes in (("shipped", {}), ("identified", identified(unit))):
            r = seeds_row(unit, changes, unit_bound, seeds)
            good = sum(1 for v in r["met"] if v >= 0.9 * args.seeds)
            lines.append(f"| {key} | {name} | {' / '.join(str(v) for v in r['met'])} | "
                         f"{good} of {len(r['met'])} | {r['rise']:.2f} | {r['settling']:.2f} "
                         f"| {r['overshoot']:.2f} |")
            print(lines[-1], flush=True)
    print("\nGoals per step: rise <= 1.1x, settling <= 1.25x the bound, overshoot <= 1 %.")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
