"""Control quality on the simulated PT326 against the honest bound, on three plants.

For each controller, on the main job's profile (29.6 -> 35 -> 45 -> 55 -> 45 -> 35 degC, 100 s
a step), measurement noise on (seed 0), each run through the one closed-loop simulation
(``pt326_control.closed_loop.simulate``: what the lock-step graph computes, sample for sample),
per step: rise (10-90 %), overshoot, 2 % settling, read by ``step_metrics`` against the
setpoint as the graph publishes it (the main job's reading, one sample before the controller
answers it), and their ratios to the **honest bound** (``bench/minimum_time_bound.py``: the
minimum-time input with at most 1 % overshoot, bang / brake / hold, noise-free, same plant).

Controllers (all with params/pt326.yaml's gains, bounds and map):

1. ``ours``: the main job's law, ``form`` of params/pt326.yaml (``predictive``);
2. ``positional``: the PI on the measurement with its derivative (the main job before issue 13);
3. ``paper``: eq. (3) as published (``velocity`` form), same gains;
4. ``single PI``: region II's gains (1.5, 0.13) everywhere, velocity form.

Plants: the default (everything was tuned on it), the mismatched one of issue 13 (sensor
hole 3, throttle 60 deg), and an untuned one (ambient 22 degC, throttle 30 deg, hole 2) that no
parameter was chosen on. The goals (issue 13), on the default and the mismatched plant, with
one parameter set: rise <= 1.1x and settling <= 1.25x the bound, overshoot <= 1 %.

Actuator noise: the standard deviation of the command over the last 40 s of the first step
to 35, 45 and 55 degC (in steady state), on the default plant, for the paper's form and ours;
and the trade-off of ours' noise parameter ``measurement_filter`` (Tf) against speed.

    .venv/bin/python bench/control_quality.py [--markdown FILE] [--bound-cache FILE] [--seed N]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
for _pkg in ("pt326_sim", "pt326_driver", "pt326_control"):
    if str(REPO / _pkg) not in sys.path:
        sys.path.insert(0, str(REPO / _pkg))
sys.path.insert(0, str(REPO / "bench"))

from minimum_time_bound import PLANTS, minimum_time_response

from pt326_control import controllers
from pt326_control.closed_loop import simulate
from pt326_control.control_loop import loop_parameters
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_control.controllers.velocity_pi import VelocitySwitchingPI
from pt326_control.minimum_time import GOALS
from pt326_control.setpoint_profile import paper_experiment
from pt326_control.step_metrics import step_metrics
from pt326_driver.bench.backends.simulated import PARAMETERS as SIM_PARAMETERS
from pt326_driver.bench.backends.simulated import backend_from_parameters
from pt326_driver.ros.params_files import node_values, read_params_file

PARAMS_FILE = REPO / "params" / "pt326.yaml"
SEED = 0
GOAL_PLANTS = tuple(PLANTS)[:2]  # the goals hold on the default and the mismatched plant
NOISE_SETPOINTS = (35.0, 45.0, 55.0)
NOISE_WINDOW_S = (60.0, 100.0)  # of a step: steady state
FILTER_SWEEP = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5)


# ---- what is run -----------------------------------------------------------------------------
def main_job_values(**changes) -> dict:
    """The switching_pi parameters of params/pt326.yaml, checked as the node checks them."""
    data = read_params_file(PARAMS_FILE)
    schema = loop_parameters() + controllers.all_parameters()
    values = schema.check({k: v for k, v in node_values(data, "switching_pi").items()
                           if k in schema})
    return {**values, **changes}


def make(name: str, **changes):
    """A fresh controller: 'ours', 'positional', 'paper' or 'single PI'."""
    values = main_job_values(**changes)
    if name == "single PI":
        return VelocitySwitchingPI(SwitchingPIConfig(kp=(1.5,), ki=(0.13,), region_bounds=(),
                                                     hysteresis=values["hysteresis"]))
    form = {"ours": values["form"], "positional": "positional", "paper": "velocity"}[name]
    return controllers.make_controller(form, values)


CONTROLLERS = ("ours", "positional", "paper", "single PI")


def backend(overrides: dict):
    """The simulated bench of params/pt326.yaml (noise on, seed 0) with ``overrides``."""
    sim = {k[len("sim."):]: v for k, v in
           node_values(read_params_file(PARAMS_FILE), "driver").items() if k.startswith("sim.")}
    return backend_from_parameters(SIM_PARAMETERS.check({**sim, "noise": True, "seed": SEED,
                                                          **overrides}))


def run_loop(controller, overrides: dict, profile):
    return simulate(backend(overrides), controller, profile)


def metrics(run, profile) -> list[dict]:
    """Per step, as the main job reads them (setpoint as published, from the first tick)."""
    r = np.array([profile.value_at(t) for t in run.t])
    return [m.as_dict() for m in step_metrics(run.t[1:], run.temperature[1:], r[1:])]


def steady_std(run, profile, setpoint: float) -> float:
    """Standard deviation of the command over the steady window of the first step to
    ``setpoint`` (V)."""
    start = next(t for t, v in zip(profile.times, profile.values) if v == setpoint)
    mask = (run.t >= start + NOISE_WINDOW_S[0]) & (run.t < start + NOISE_WINDOW_S[1])
    return float(np.std(run.command[mask]))


# ---- the bound ---------------------------------------------------------------------------------
def bounds(profile, cache: Path | None) -> dict:
    """{plant: [{rise_time_s, settling_time_s, overshoot_pct, ...} per step]} (minutes)."""
    if cache and cache.exists():
        return json.loads(cache.read_text())
    out = {}
    for name, overrides in PLANTS.items():
        out[name] = [s.as_dict() for s in minimum_time_response(overrides, profile)["steps"]]
    if cache:
        cache.write_text(json.dumps(out, indent=1))
    return out


# ---- comparisons -------------------------------------------------------------------------------
def _ratio(a, b):
    return None if a is None or not b else a / b


def with_ratios(rows: list[dict], bound: list[dict]) -> list[dict]:
    for m, b in zip(rows, bound):
        m["judged"] = b.get("judged", True)
        m["rise_ratio"] = _ratio(m["rise_time_s"], b["rise_time_s"])
        m["settling_ratio"] = _ratio(m["settling_time_s"], b["settling_time_s"])
    return rows


def misses(rows: list[dict]) -> list[str]:
    """What misses the goals, step by step."""
    out = []
    for m in rows:
        if not m.get("judged", True):  # smaller than minimum_time.SMALLEST_JUDGED_STEP
            continue
        step = f"{m['from_degC']:.0f}->{m['to_degC']:.0f}"
        if m["rise_ratio"] is None or m["rise_ratio"] > GOALS["rise"]:
            out.append(f"{step} rise x{_fmt(m['rise_ratio'], '.2f')}")
        if m["settling_ratio"] is None or m["settling_ratio"] > GOALS["settling"]:
            out.append(f"{step} settling x{_fmt(m['settling_ratio'], '.2f')}")
        if m["overshoot_pct"] is None or m["overshoot_pct"] > GOALS["overshoot_pct"]:
            out.append(f"{step} overshoot {_fmt(m['overshoot_pct'], '.2f')} %")
    return out


def evaluate(profile, bound: dict) -> dict:
    """{plant: {controller: {"steps": [...], "std": {setpoint: V}}}}."""
    out = {}
    for plant, overrides in PLANTS.items():
        out[plant] = {}
        for name in CONTROLLERS:
            run = run_loop(make(name), overrides, profile)
            out[plant][name] = {
                "steps": with_ratios(metrics(run, profile), bound[plant]),
                "std": {str(s): steady_std(run, profile, s) for s in NOISE_SETPOINTS}}
    return out


def filter_sweep(profile, bound: dict) -> list[dict]:
    """Ours with measurement_filter = Tf: noise at 35/45/55 degC (default plant) and the worst
    ratios over the goal plants."""
    rows = []
    for tf in FILTER_SWEEP:
        row = {"Tf": tf, "std": {}, "worst_rise": 0.0, "worst_settling": 0.0,
               "worst_overshoot": 0.0, "misses": 0}
        for plant in GOAL_PLANTS:
            run = run_loop(make("ours", measurement_filter=tf), PLANTS[plant], profile)
            steps = with_ratios(metrics(run, profile), bound[plant])
            if plant == GOAL_PLANTS[0]:
                row["std"] = {str(s): steady_std(run, profile, s) for s in NOISE_SETPOINTS}
            row["misses"] += len(misses(steps))
            for m in steps:
                row["worst_rise"] = max(row["worst_rise"], m["rise_ratio"] or np.inf)
                row["worst_settling"] = max(row["worst_settling"], m["settling_ratio"] or np.inf)
                row["worst_overshoot"] = max(row["worst_overshoot"], m["overshoot_pct"] or 0.0)
        rows.append(row)
    return rows


# ---- the report --------------------------------------------------------------------------------
def _fmt(v, spec=".1f"):
    return "-" if v is None else format(v, spec)


def plant_table(plant: str, table: dict, bound: list[dict]) -> list[str]:
    lines = [f"### {plant}", "",
             "| controller | " + " | ".join(f"{b['from_degC']:.1f} -> {b['to_degC']:.0f}"
                                           for b in bound) + " |",
             "|---|" + "---|" * len(bound),
             "| **bound** rise / settling s | " + " | ".join(
                 f"{_fmt(b['rise_time_s'])} / {_fmt(b['settling_time_s'])}" for b in bound)
             + " |"]
    for name, res in table.items():
        cells = [f"{_fmt(m['rise_time_s'])} (x{_fmt(m['rise_ratio'], '.2f')}) / "
                 f"{_fmt(m['settling_time_s'])} (x{_fmt(m['settling_ratio'], '.2f')}) / "
                 f"{_fmt(m['overshoot_pct'], '.2f')} %" for m in res["steps"]]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    missed = misses(table["ours"]["steps"])
    goal = plant in GOAL_PLANTS
    verdict = ("meets every goal" if not missed else "misses " + "; ".join(missed))
    lines += ["", f"Cells: rise s (x bound) / 2 % settling s (x bound) / overshoot. "
              f"**ours** {verdict}" + ("." if goal else " (no goal here: reported only)."), ""]
    return lines


def noise_table(results: dict) -> list[str]:
    plant = GOAL_PLANTS[0]
    lines = [f"### Actuator noise in steady state ({plant})", "",
             "| controller | " + " | ".join(f"std u at {s:.0f} degC, V"
                                           for s in NOISE_SETPOINTS) + " |",
             "|---|" + "---|" * len(NOISE_SETPOINTS)]
    for name in ("paper", "ours", "positional"):
        std = results[plant][name]["std"]
        lines.append(f"| {name} | " + " | ".join(f"{std[str(s)]:.3f}" for s in NOISE_SETPOINTS)
                     + " |")
    ours, paper = results[plant]["ours"]["std"], results[plant]["paper"]["std"]
    quiet = all(ours[str(s)] <= paper[str(s)] for s in NOISE_SETPOINTS)
    lines += ["", "**ours** is " + ("no noisier than the paper's PI at every setpoint."
                                    if quiet else "noisier than the paper's PI somewhere."), ""]
    return lines


def sweep_table(rows: list[dict]) -> list[str]:
    lines = ["### ours: the measurement filter Tf, noise against speed", "",
             "| Tf s | std u 35 / 45 / 55 degC, V | worst rise x | worst settling x | "
             "worst overshoot % | goal misses (2 plants) |", "|---|---|---|---|---|---|"]
    for r in rows:
        std = " / ".join(f"{r['std'][str(s)]:.3f}" for s in NOISE_SETPOINTS)
        lines.append(f"| {r['Tf']:.2f} | {std} | {r['worst_rise']:.2f} | "
                     f"{r['worst_settling']:.2f} | {r['worst_overshoot']:.2f} | {r['misses']} |")
    return [*lines, ""]


def report(results: dict, bound: dict, sweep: list[dict], seconds: float) -> str:
    v = main_job_values()
    head = [f"Profile {list(paper_experiment().values)} degC x 100 s from ambient, noise on "
            f"(seed {SEED}), each run through `closed_loop.simulate`; ours = params/pt326.yaml, "
            f"form `{v['form']}`, kp {v['kp']}, ki {v['ki']}, measurement_filter "
            f"{v['measurement_filter']} s. Goals (default and mismatched plant): rise <= "
            f"{GOALS['rise']}x, settling <= {GOALS['settling']}x the bound, overshoot <= "
            f"{GOALS['overshoot_pct']} %. Machine: {platform.machine()}, Python "
            f"{platform.python_version()}; {seconds:.0f} s.", ""]
    body = []
    for plant in PLANTS:
        body += plant_table(plant, results[plant], bound[plant])
    return "\n".join(head + body + noise_table(results) + sweep_table(sweep))


def run(quick: bool = False, bound_cache: Path | None = None) -> dict:
    """For bench/run_all.py: the whole comparison (quick: without the Tf sweep); the bound
    takes ~3 min unless cached."""
    t0 = time.perf_counter()
    profile = paper_experiment()
    cached = bool(bound_cache and bound_cache.exists())
    bound = bounds(profile, bound_cache)
    results = evaluate(profile, bound)
    sweep = [] if quick else filter_sweep(profile, bound)
    return {"bound": bound, "results": results, "sweep": sweep,
            "markdown": report(results, bound, sweep, time.perf_counter() - t0)
            + ("\n(The bound was read from a cache this script had computed: "
               f"`--bound-cache {bound_cache.name}`.)\n" if cached else "")}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--markdown", type=Path, help="also write the report here")
    p.add_argument("--json", type=Path, help="also write the numbers here")
    p.add_argument("--bound-cache", type=Path, help="read the bound from this JSON if it "
                   "exists, else compute it (~3 min) and write it there")
    p.add_argument("--no-sweep", action="store_true", help="skip the Tf sweep")
    p.add_argument("--seed", type=int, default=SEED, help="the bench's noise seed (the report's "
                   f"is {SEED}; others show how much a result owes to one noise sequence)")
    args = p.parse_args(argv)
    globals()["SEED"] = args.seed
    res = run(args.no_sweep, args.bound_cache)
    print(res["markdown"])
    if args.markdown:
        args.markdown.write_text("## Control quality against the honest bound\n\nCommand: "
                                 "`.venv/bin/python bench/control_quality.py --markdown "
                                 "bench/control_quality.md`\n\n" + res["markdown"] + "\n")
    if args.json:
        args.json.write_text(json.dumps({k: v for k, v in res.items() if k != "markdown"},
                                        indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
