"""Control quality on the nonlinear simulated PT326, against the paper and the physical limit.

For each controller, on the main job's setpoint profile (29.6 -> 35 -> 45 -> 55 -> 45 -> 35 degC,
100 s a step), with measurement noise on and the same seed for all, per setpoint step: rise
time (10-90 %), overshoot, 2 % settling time, IAE, and the largest actuator jump at a region
switch. The loop is the pure cores in one Python loop (PT326Plant -> eq. 1 -> SwitchingPI ->
PT326Plant), sample for sample what the ROS graph computes in lock-step.

Controllers:
1. ``paper``: eq. (3) exactly as published: the Tustin velocity difference equation
   u[k] = u[k-1] + (Kp + Ki Ts/2) e[k] + (Ki Ts/2 - Kp) e[k-1], output clamped to 0..4.095 V,
   gains switched on the region of u[k-1] (bounds 1 and 2 V, no hysteresis).
2. ``single PI``: region II's gains (1.5, 0.13) everywhere, same velocity form.
3. ``ours``: what ``switching_pi`` runs with params/pt326.yaml (the main job's parameters).
4. ``bound``: the minimum-time response with at most 1 % overshoot (bench/minimum_time_bound.py,
   where it is documented): full heater (or heater off for a fall) for a searched time, an
   optional opposite pulse, then the holding input, on the same plant from the previous
   setpoint's steady state, noise-free. No controller of this loop can settle faster.

Each controller's rise and settling times are also given as a ratio to the bound's. The whole
comparison runs on three plants with the same gains and feedforward map: the default plant, a
mismatched one (sensor at position 3, throttle at 60 deg) and one no parameter was tuned on
(ambient 22 degC, throttle 30 deg, sensor at position 2).

    .venv/bin/python bench/control_quality.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
from pathlib import Path

import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
for pkg in ("pt326_sim", "pt326_driver", "pt326_control"):
    sys.path.insert(0, str(REPO / pkg))

from pt326_control.setpoint_profile import paper_experiment  # noqa: E402
from pt326_control.step_metrics import step_metrics  # noqa: E402
from pt326_control.switching_pi import SwitchingPI, SwitchingPIConfig  # noqa: E402
from pt326_control.switching_pi_node import config_from_parameters  # noqa: E402
from pt326_driver.calibration import Calibration  # noqa: E402
from pt326_sim.plant import PT326Plant, plant_with  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from minimum_time_bound import PLANTS, BoundStep, minimum_time_response  # noqa: E402
from minimum_time_bound import table as bound_table  # noqa: E402

TS = 0.1
SEED = 0
GOALS = {"rise": 1.1, "settling": 1.25, "overshoot_pct": 1.0}


def main_job_config() -> SwitchingPIConfig:
    """The switching_pi parameters of params/pt326.yaml, read as the node reads them."""
    p = yaml.safe_load((REPO / "params" / "pt326.yaml").read_text())["switching_pi"][
        "ros__parameters"]
    return config_from_parameters(p)


def controllers() -> dict[str, SwitchingPIConfig]:
    return {
        "paper": SwitchingPIConfig(form="paper", hysteresis=0.0),
        "single PI": SwitchingPIConfig(kp=(1.5,), ki=(0.13,), region_bounds=(), form="paper",
                                       hysteresis=0.0),
        "ours": main_job_config(),
    }


def make_plant(overrides: dict) -> PT326Plant:
    return plant_with(seed=SEED, **overrides)


def closed_loop(config: SwitchingPIConfig, overrides: dict, profile) -> dict:
    plant, cal, ctrl = make_plant(overrides), Calibration(), SwitchingPI(config)
    n = int(round(profile.end / TS))
    t = np.arange(n) * TS
    y, u, r, switched = (np.empty(n) for _ in range(4))
    for k in range(n):
        r[k] = profile.value_at(t[k])
        y[k] = cal.temperature(plant.measure())
        step = ctrl.update(r[k], y[k])
        u[k], switched[k] = step.output, step.switched
        plant.set_input(u[k])
        plant.step(TS)
    return {"t": t, "y": y, "u": u, "r": r, "switched": switched.astype(bool)}


def switch_jumps(run: dict) -> tuple[float, float]:
    """(largest |u[k] - u[k-1]| at a sample where the active region changed, the 99th
    percentile of |u[k] - u[k-1]| over the other unsaturated samples) in volts: a switch is a
    visible bump only if it stands out of the actuator's ordinary sample-to-sample motion."""
    u = run["u"]
    du = np.abs(np.diff(u, prepend=u[0]))
    at = du[run["switched"]]
    inside = (u > 0.0) & (u < 4.095) & ~run["switched"]
    floor = float(np.percentile(du[inside], 99)) if inside.any() else 0.0
    return (float(at.max()) if at.size else 0.0), floor


def evaluate(overrides: dict, profile) -> dict:
    out = {"bound": minimum_time_response(overrides, profile)}
    for name, cfg in controllers().items():
        out[name] = closed_loop(cfg, overrides, profile)
    table = {}
    for name, run in out.items():
        rows = step_metrics(run["t"], run["y"], run["r"])
        table[name] = {"steps": [m.as_dict() for m in rows], "switch_jump_V": switch_jumps(run)}
    table["bound"]["inputs"] = [b.as_dict() for b in out["bound"]["steps"]]
    bound = table["bound"]["steps"]
    for name, res in table.items():
        for m, b in zip(res["steps"], bound):
            m["rise_ratio"] = _ratio(m["rise_time_s"], b["rise_time_s"])
            m["settling_ratio"] = _ratio(m["settling_time_s"], b["settling_time_s"])
    return table


def _ratio(a, b):
    return None if a is None or not b else a / b


def _fmt(v, spec=".1f"):
    return "-" if v is None else format(v, spec)


def markdown(results: dict) -> str:
    lines = []
    for plant_name, table in results.items():
        lines += [f"### {plant_name}", "",
                  "The bound's inputs (bench/minimum_time_bound.py):", "",
                  bound_table([BoundStep(**b) for b in table["bound"]["inputs"]]), "",
                  "| controller | step (degC) | rise s (x bound) | overshoot % | "
                  "settling s (x bound) | IAE degC.s | max jump at a switch V "
                  "(99th pct elsewhere) |",
                  "|---|---|---|---|---|---|---|"]
        for name, res in table.items():
            for m in res["steps"]:
                lines.append(
                    f"| {name} | {m['from_degC']:.1f} -> {m['to_degC']:.1f} | "
                    f"{_fmt(m['rise_time_s'])} ({_fmt(m['rise_ratio'], '.2f')}) | "
                    f"{_fmt(m['overshoot_pct'], '.2f')} | {_fmt(m['settling_time_s'])} "
                    f"({_fmt(m['settling_ratio'], '.2f')}) | {m['iae_degC_s']:.1f} | "
                    f"{res['switch_jump_V'][0]:.3f} ({res['switch_jump_V'][1]:.3f}) |")
        lines.append("")
        lines.append(verdict(table))
        lines.append("")
    return "\n".join(lines)


def verdict(table: dict) -> str:
    """Where 'ours' stands against the goals, step by step."""
    misses = []
    for m in table["ours"]["steps"]:
        step = f"{m['from_degC']:.0f}->{m['to_degC']:.0f}"
        if m["rise_ratio"] is None or m["rise_ratio"] > GOALS["rise"]:
            misses.append(f"{step} rise x{_fmt(m['rise_ratio'], '.2f')}")
        if m["settling_ratio"] is None or m["settling_ratio"] > GOALS["settling"]:
            misses.append(f"{step} settling x{_fmt(m['settling_ratio'], '.2f')}")
        if m["overshoot_pct"] is None or m["overshoot_pct"] > GOALS["overshoot_pct"]:
            misses.append(f"{step} overshoot {_fmt(m['overshoot_pct'], '.2f')} %")
    goals = (f"goals: rise <= {GOALS['rise']}x bound, 2 % settling <= {GOALS['settling']}x "
             f"bound, overshoot <= {GOALS['overshoot_pct']} %")
    return f"**ours** meets all {goals}." if not misses else (
        f"**ours** against the {goals}: misses {'; '.join(misses)}.")


def run(quick: bool = False) -> dict:
    profile = paper_experiment()  # all three plants even when quick: it takes seconds
    results = {name: evaluate(over, profile) for name, over in PLANTS.items()}
    header = (f"Nonlinear simulated plant, profile {list(profile.values)} degC x "
              f"{profile.times[1]:.0f} s, noise on, seed {SEED}; machine: "
              f"{platform.processor() or platform.machine()}, Python {platform.python_version()}."
              f"\n\n'ours' = params/pt326.yaml: {describe(main_job_config())}\n")
    return {"results": results, "markdown": header + "\n" + markdown(results)}


def describe(c: SwitchingPIConfig) -> str:
    ff = (f"feedforward map {list(zip(c.feedforward_temperatures, c.feedforward_inputs))}"
          if c.feedforward_temperatures else "no feedforward")
    d = (f"derivative on the measurement Td {c.derivative_time} s (filter {c.derivative_filter} s)"
         if c.derivative_time > 0 else "no derivative")
    return (f"form {c.form}, kp {list(c.kp)}, ki {list(c.ki)}, bounds {list(c.region_bounds)}, "
            f"hysteresis {c.hysteresis} V, {ff}, {d}.")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="the same (it is fast already)")
    p.add_argument("--json", help="also write the numbers here")
    args = p.parse_args(argv)
    res = run(args.quick)
    print(res["markdown"])
    if args.json:
        Path(args.json).write_text(json.dumps(res["results"], indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
