"""Commissioning's identification against the truth, on a family of units and the named plants.

For every unit (the three named plants of ``pt326_sim.units`` and ``--count`` random units of
the family, seed ``--family-seed``), on the simulated bench with measurement noise on (seed =
the unit's row) through the driver's ``BenchLoop`` and interlock
(``commissioning.open_loop``): the designed two-stage experiment
(``commissioning.experiment``), the heater model fitted on the whole record
(``identification.heater_fit``), and, against the unit's true values (``model_of_plant``):

* **map**: the largest error of the identified steady-state rise over ambient, relative to
  the true rise (at least 1 degC), on 81 inputs from 0 V to the top level whose true steady
  state is at most the limit (70 degC: what the bench can hold); goal 2 %;
* **tau**: the largest relative error of the time constant at the knots a step ends at (the
  staircase that only rises never returns to 0 V, so it says nothing of tau(0 V); a top
  level the limit cut to a pulse has its time constant tied to the knot below, reported as
  "pulse"); goal 10 %;
* the sensor lag and the transport delay (s), the experiment's duration and peak, the trip.

Beside it, on the named plants, today's experiment: the paper's staircase (0 1 2 3 V, 60 s
each; ``--down-steps``: and back) fitted by the same heater model, and ``identify``'s FOPDT
per region (its rising tau against the truth at the step's end level).

    .venv/bin/python bench/commissioning_accuracy.py [--count 20] [--markdown FILE]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_identification.commissioning.experiment import (
    run_identification_experiment,
)
from pt326_identification.commissioning.open_loop import run_schedule
from pt326_identification.identification.heater_fit import fit_heater_model
from pt326_identification.identification.heater_model import model_of_plant
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.regional_models import identify_steps
from pt326_identification.identification.staircase import Staircase
from pt326_sim.plant import PT326Plant
from pt326_sim.units import NAMED_UNITS, unit_family

import _common  # noqa: F401  (the packages on the path)

TS = 0.1
LIMIT = 70.0
GOALS = {"map_pct": 2.0, "tau_pct": 10.0}


def entered(u) -> set[float]:
    """The levels a step ends at (the knots whose time constant the record shows)."""
    u = np.asarray(u)
    return {float(v) for v in u[1:][np.diff(u) != 0]}


def errors(model, unit, top: float, tied: bool, u) -> dict:
    truth = model_of_plant(unit, model.knots)
    grid = np.linspace(0.0, top, 81)
    grid = grid[truth.steady_state(grid) <= LIMIT]
    rise = truth.steady_rise(grid)
    map_err = float(np.max(np.abs(model.steady_rise(grid) - rise) / np.maximum(rise, 1.0)))
    seen = entered(u)
    knots = [k for k in model.knots if not (tied and k == model.knots[-1])
             and any(abs(k - v) < 1e-6 for v in seen)]
    tau_err = max(abs(float(model.time_constant(k) / truth.time_constant(k)) - 1)
                  for k in knots)
    return {"map_pct": 100 * map_err, "tau_pct": 100 * tau_err,
            "lag_err_s": model.sensor_lag - unit.sensor_lag,
            "delay_err_s": model.transport_delay - unit.transport_delay}


def commissioned(unit, seed: int) -> dict:
    backend = SimulatedBackend(PT326Plant(unit, seed=seed))
    trips = []

    def run(levels, durations):
        r = run_schedule(backend, SetpointProfile.from_steps(levels, durations), TS)
        trips.append(r.tripped)
        return r.applied, r.temperature

    t0 = time.perf_counter()
    e = run_identification_experiment(run, unit.ambient_temperature, LIMIT, TS)
    wall = time.perf_counter() - t0
    row = errors(e.fit.model, unit, max(e.design.levels), e.tied_top, e.u)
    return {**row, "duration_s": e.design.duration, "peak_degC": float(e.y.max()),
            "trip": next((t for t in trips if t), None), "pulse": e.tied_top,
            "top_V": max(e.design.levels), "fit_percent": e.fit.fit_percent, "wall_s": wall}


def staircase(unit, seed: int, down: bool) -> dict:
    stairs = Staircase.from_levels(down_steps=down)  # step_test's: the paper's, 60 s each
    levels = stairs.levels
    r = run_schedule(SimulatedBackend(PT326Plant(unit, seed=seed)), stairs.schedule, TS)
    fit = fit_heater_model(r.applied, r.temperature, TS)
    row = errors(fit.model, unit, 3.0, False, r.applied)
    record = RecordedData(r.t, r.applied, r.temperature, TS, "sim", plant="pt326")
    truth = PT326Plant(unit, seed=None)
    fopdt = [abs(float(reg.fits["fopdt"].model.tau) / truth.time_constant(b) - 1)
             for reg, b in zip(identify_steps(record).regions, (1.0, 2.0, 3.0))]
    return {**row, "duration_s": stairs.end, "fopdt_tau_pct": 100 * max(fopdt), "levels": levels}


def _f(v, spec=".2f"):
    return "-" if v is None else format(v, spec)


def run(quick: bool = False, count: int = 20, family_seed: int = 0) -> dict:
    """For bench/run_all.py: the tables (quick: 5 random units, no staircase comparison)."""
    started = time.perf_counter()
    count = 5 if quick else count
    units = [(u.key, u.params) for u in NAMED_UNITS] + [
        (f"unit {i + 1}", u) for i, u in enumerate(unit_family(count, family_seed))]
    lines = ["| unit | ambient degC | hole | throttle deg | sensor lag s | experiment s | top V "
             "| peak degC | fit % | map err % | tau err % | lag err s | delay err s | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for i, (name, unit) in enumerate(units):
        r = commissioned(unit, seed=i)
        rows.append(r)
        top = f"{r['top_V']:g}" + (" (pulse)" if r["pulse"] else "")
        lines.append(f"| {name} | {unit.ambient_temperature:.1f} | {unit.sensor_position} | "
                     f"{unit.throttle_deg:.0f} | {unit.sensor_lag:.2f} | {r['duration_s']:.0f} "
                     f"| {top} | {r['peak_degC']:.1f}{' TRIP' if r['trip'] else ''} | "
                     f"{r['fit_percent']:.2f} | {r['map_pct']:.2f} | {r['tau_pct']:.2f} | "
                     f"{r['lag_err_s']:+.3f} | {r['delay_err_s']:+.3f} | {r['wall_s']:.1f} |")
        print(lines[-1], flush=True)
    durations = [r["duration_s"] for r in rows]
    summary = (f"{len(rows)} units (the 3 named + {count} of family seed {family_seed}): map "
               f"error at most {max(r['map_pct'] for r in rows):.2f} % (goal "
               f"{GOALS['map_pct']:g} %), time constants at most "
               f"{max(r['tau_pct'] for r in rows):.2f} % (goal {GOALS['tau_pct']:g} %); "
               f"experiment {min(durations):.0f}-{max(durations):.0f} s (mean "
               f"{np.mean(durations):.0f} s); trips: {sum(1 for r in rows if r['trip'])}; "
               f"pulses at the top: {sum(1 for r in rows if r['pulse'])}.")
    text = ["### Identification accuracy on the family", "", *lines, "", summary, ""]
    if not quick:
        text += ["### Against today's staircase (named plants)", "",
                 *comparison(units[:len(NAMED_UNITS)], rows), ""]
    text.append(f"Wall time {time.perf_counter() - started:.0f} s.")
    return {"rows": rows, "markdown": "\n".join(text)}


def comparison(units, rows) -> list[str]:
    comp = ["| unit | experiment | s | map err % | tau err % (heater model) | "
            "tau err % (identify, FOPDT per region) |", "|---|---|---|---|---|---|"]
    for i, (name, unit) in enumerate(units):
        r = rows[i]
        comp.append(f"| {name} | designed (commission) | {r['duration_s']:.0f} | "
                    f"{r['map_pct']:.2f} | {r['tau_pct']:.2f} | - |")
        for down in (False, True):
            s = staircase(unit, seed=i, down=down)
            comp.append(f"| {name} | staircase{' + down steps' if down else ''} | "
                        f"{s['duration_s']:.0f} | {s['map_pct']:.2f} | {s['tau_pct']:.2f} | "
                        f"{s['fopdt_tau_pct']:.1f} |")
    return comp


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--count", type=int, default=20, help="random units (default 20)")
    p.add_argument("--family-seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="5 units, no staircase comparison")
    p.add_argument("--markdown", type=Path, help="also write the tables here")
    args = p.parse_args(argv)
    text = run(args.quick, args.count, args.family_seed)["markdown"]
    print(text)
    if args.markdown:
        args.markdown.write_text("## Commissioning: identification accuracy\n\nCommand: "
                                 "`.venv/bin/python bench/commissioning_accuracy.py`\n\n"
                                 + text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
