"""Issue 20's goals: commission once, then the main job with the deployed params file.

For each unit (the three named plants of ``pt326_sim.units`` and ``--family N`` random units
of ``unit_family(N, --family-seed)``, seed 0 by default; another seed draws units nothing was
tuned on): ``commission --plant-file UNIT --seed 0`` on the simulated bench in lock-step (its
wall time measured), then the main job's law with the deployed
``params.yaml``'s controller section on the same unit (``closed_loop.simulate``, the main
job's profile 35/45/55/45/35 degC x 100 s) with noise seeds 1..``--seeds`` (never the
commissioning's 0). Per step: rise / 2 % settling as multiples of the unit's own minimum-time
bound (``pt326_control.minimum_time``) and the overshoot, read on the temperature the sensor
really had (``twin_tuner.SensedBackend``: the loop sees the noisy measurement; on the
measurement, the noise alone reads as up to ~1 % overshoot at 55 degC) and, for comparison,
on the measurement. A step smaller than ``minimum_time.SMALLEST_JUDGED_STEP`` (a first
setpoint just above a warm room) has no goals. Goals: every step rise <= 1.1x,
settling <= 1.25x, overshoot <= 1 % in at least 9 of 10 seeds; no step of the family worse
than 1.5x settling or 2 % overshoot; on the default plant the commissioned law's IAE per step
within 3 % of params/pt326.yaml's (same seeds); the whole commission <= 30 s wall.

Parallel-safe (``--jobs``: one process per unit, each in its own temporary directory).

    .venv/bin/python bench/commissioning_quality.py [--family 20] [--seeds 10] [--jobs 2]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from control_quality import main_job_values

from pt326_control.minimum_time import minimum_time_bound
from pt326_control.setpoint_profile import paper_experiment
from pt326_driver.ros.params_files import node_values, read_params_file
from pt326_identification.tuning.twin_tuner import (
    GOALS,
    controller_values,
    run_on,
    step_rows,
    step_score,
)
from pt326_sim.plant_file import write_plant_file
from pt326_sim.units import NAMED_UNITS, unit_family

import _common  # noqa: F401  (the packages on the path)

PROFILE = paper_experiment()
FAMILY_LIMITS = {"settling": 1.5, "overshoot_pct": 2.0}
IAE_TOLERANCE = 0.03


def step_ok(m: dict) -> bool:
    """Every goal met (a step smaller than minimum_time.SMALLEST_JUDGED_STEP has none)."""
    return step_score(m) <= 1.0


def seeds_runs(unit, values: dict, bound, seeds) -> tuple[list[list[dict]], list[list[dict]]]:
    """Per seed, the steps read on the sensor's true temperature (the goals) and on the
    measurement."""
    true, measured = [], []
    for seed in seeds:
        run, sensed = run_on(unit, values, PROFILE, seed)
        true.append(step_rows(run, PROFILE, bound, sensed))
        measured.append(step_rows(run, PROFILE, bound))
    return true, measured


def commission_unit(key: str, unit, seeds: tuple[int, ...], compare_hand_set: bool) -> dict:
    from pt326_identification.commissioning import commission

    bound = minimum_time_bound(unit, PROFILE)
    with tempfile.TemporaryDirectory() as tmp:
        plant_file = write_plant_file(Path(tmp) / "unit.yaml", unit)
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(io.StringIO()):
            code = commission.main(["--output-dir", str(Path(tmp) / "c"), "--plant-file",
                                    str(plant_file), "--seed", "0"])
        wall = time.perf_counter() - t0
        if code != 0:
            return {"key": key, "error": f"commission exit {code}", "wall_s": wall}
        data = read_params_file(Path(tmp) / "c" / "params.yaml")
    values = controller_values(node_values(data, "switching_pi"), {})
    runs, measured = seeds_runs(unit, values, bound, seeds)
    met = [sum(step_ok(r[i]) for r in runs) for i in range(len(bound))]
    met_measured = [sum(step_ok(r[i]) for r in measured) for i in range(len(bound))]
    flat = [m for r in runs for m in r if m.get("judged", True)]
    row = {"key": key, "wall_s": wall, "met": met, "met_measured": met_measured,
           "worst_rise": max(m["rise_ratio"] or math.inf for m in flat),
           "worst_settling": max(m["settling_ratio"] or math.inf for m in flat),
           "worst_overshoot": max(m["overshoot_pct"] or 0.0 for m in flat),
           "brake_pulse": values["brake_pulse"], "kp": values["kp"]}
    if compare_hand_set:
        hand, _ = seeds_runs(unit, main_job_values(), bound, seeds)
        row["iae_ratio"] = [sum(r[i]["iae_degC_s"] for r in runs)
                            / sum(r[i]["iae_degC_s"] for r in hand) for i in range(len(bound))]
    return row


def _fmt_row(r: dict, seeds: int) -> str:
    if "error" in r:
        return f"| {r['key']} | {r['error']} | | | | | | | {r['wall_s']:.1f} |"
    good = sum(1 for v in r["met"] if v >= 0.9 * seeds)
    on_y = sum(1 for v in r["met_measured"] if v >= 0.9 * seeds)
    return (f"| {r['key']} | {' / '.join(str(v) for v in r['met'])} | {good} of "
            f"{len(r['met'])} | {on_y} | {r['worst_rise']:.2f} | {r['worst_settling']:.2f} | "
            f"{r['worst_overshoot']:.2f} | {'pulse' if r['brake_pulse'] else 'lookahead'} | "
            f"{r['wall_s']:.1f} |")


def run(quick: bool = False, family: int | None = None, seeds: int | None = None,
        jobs: int = 2, family_seed: int = 0, named: bool = True) -> dict:
    family = (2 if quick else 20) if family is None else family
    seeds = (3 if quick else 10) if seeds is None else seeds
    seed_list = tuple(range(1, seeds + 1))
    units = [(u.key, u.params, u.key == "default") for u in NAMED_UNITS] if named else []
    units += [(f"unit {i + 1}", u, False)
              for i, u in enumerate(unit_family(family, family_seed))]
    t0 = time.perf_counter()
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            rows = list(pool.map(commission_unit, [k for k, _, _ in units],
                                 [u for _, u, _ in units], [seed_list] * len(units),
                                 [c for _, _, c in units]))
    else:
        rows = [commission_unit(k, u, seed_list, c) for k, u, c in units]
    options = (f" --family-seed {family_seed}" if family_seed else "") + \
        ("" if named else " --no-named")
    lines = [f"Command: `.venv/bin/python bench/commissioning_quality.py --family {family} "
             f"--seeds {seeds} --jobs {jobs}{options}`; {time.perf_counter() - t0:.0f} s.",
             "",
             "Per unit: commission once (noise seed 0, lock-step), then the main job with "
             "the deployed params.yaml on the same unit, noise seeds "
             f"1-{seeds}. Goals per step: rise <= {GOALS['rise']}x, settling <= "
             f"{GOALS['settling']}x the unit's minimum-time bound, overshoot <= "
             f"{GOALS['overshoot_pct']} %, in >= 90 % of the seeds.", "",
             "Read on the sensor's true temperature (the loop sees the noisy measurement); "
             "the column *on the measurement* reads the same runs on what the DAQ measured.",
             "",
             f"| unit | seeds (of {seeds}) meeting every goal, per step | steps in >= 90 % | "
             "on the measurement | worst rise x | worst settling x | worst overshoot % | "
             "brake | commission wall s |",
             "|---|---|---|---|---|---|---|---|---|"]
    lines += [_fmt_row(r, seeds) for r in rows]
    ok = [r for r in rows if "error" not in r]
    steps_met = sum(sum(1 for v in r["met"] if v >= 0.9 * seeds) for r in ok)
    steps_met_y = sum(sum(1 for v in r["met_measured"] if v >= 0.9 * seeds) for r in ok)
    fam = [r for r in ok if r["key"].startswith("unit")]
    lines += ["", f"Steps meeting the goals in >= 90 % of seeds: {steps_met} of "
              f"{5 * len(ok)} ({steps_met_y} read on the measurement); family worst settling "
              f"{max((r['worst_settling'] for r in fam), default=0):.2f}x (limit "
              f"{FAMILY_LIMITS['settling']}), worst overshoot "
              f"{max((r['worst_overshoot'] for r in fam), default=0):.2f} % (limit "
              f"{FAMILY_LIMITS['overshoot_pct']}); commission wall time "
              f"{min(r['wall_s'] for r in rows):.1f}-{max(r['wall_s'] for r in rows):.1f} s "
              f"(goal 30 s; {jobs} job(s) on a shared machine)."]
    default = next((r for r in ok if "iae_ratio" in r), None)
    if default:
        lines.append("Default plant, the commissioned law's IAE per step / params/pt326.yaml's "
                     "(same seeds; goal <= 1.03): "
                     + ", ".join(f"{v:.3f}" for v in default["iae_ratio"]))
    return {"rows": rows, "markdown": "\n".join(lines)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=10, help="noise seeds 1..N (default 10)")
    p.add_argument("--family", type=int, default=20, help="random units (default 20)")
    p.add_argument("--jobs", type=int, default=1, help="processes (default 1)")
    p.add_argument("--family-seed", type=int, default=0,
                   help="draw the family with this seed (default 0, RESULTS.md's; another "
                        "seed gives units nothing was tuned on)")
    p.add_argument("--no-named", dest="named", action="store_false",
                   help="the random family only, not the three named plants")
    args = p.parse_args(argv)
    print(run(family=args.family, seeds=args.seeds, jobs=args.jobs,
              family_seed=args.family_seed, named=args.named)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
