"""How well commissioning's first reach check knows what a unit can reach.

After the experiment's first stage (0 -> 1 -> 2 V), ``commission`` predicts the temperature
the heater reaches at its limit from the paper's bench scaled to the first fit (its rise and
time constant at 2 V): the map above 2 V is the paper's shape, not the unit's. This prints that
estimate against the unit's true reach (``pt326_sim.units.highest_temperature``) on the three
named plants and three families of 20 random units (seeds 0, 3 and 7), each with its own
noise seed, so ``pre_checks.REACH_EXTRAPOLATION`` (how far below the truth stage 1 may read)
comes from a command anyone can run.

    .venv/bin/python bench/commissioning_reach.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bench.backends.simulated import SimulatedBackend
from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import InterlockConfig
from pt326_identification.commissioning.experiment import (
    STAGE1_HOLD,
    STAGE1_LEVELS,
    paper_prior,
    scaled_prior,
)
from pt326_identification.commissioning.open_loop import run_schedule
from pt326_identification.commissioning.pre_checks import REACH_EXTRAPOLATION
from pt326_identification.identification.experiment_design import design_experiment
from pt326_identification.identification.heater_fit import fit_heater_model
from pt326_sim.facts import SAMPLE_TIME as TS
from pt326_sim.plant import PT326Plant
from pt326_sim.units import NAMED_UNITS, highest_temperature, unit_family

import _common  # noqa: F401  (the packages on the path)

FAMILY_SEEDS = (0, 3, 7)


def stage1_estimate(unit, seed: int) -> float:
    """What the reach check after stage 1 predicts for ``unit`` (degC)."""
    ambient = unit.ambient_temperature
    design = design_experiment(paper_prior(ambient), 70.0, TS, hold=STAGE1_HOLD,
                               rising=STAGE1_LEVELS, falling=(), require_regions=False)
    r = run_schedule(SimulatedBackend(PT326Plant(unit, seed=seed)),
                     SetpointProfile.from_steps(design.levels, design.durations), TS,
                     InterlockConfig(), Calibration())
    prior = scaled_prior(fit_heater_model(r.applied, r.temperature, TS).model,
                         paper_prior(ambient))
    return float(prior.steady_state(prior.input_max))


def main() -> int:
    units = [(u.key, u.params) for u in NAMED_UNITS]
    for fs in FAMILY_SEEDS:
        units += [(f"family {fs} unit {i + 1}", u) for i, u in enumerate(unit_family(20, fs))]
    errors = []
    for seed, (key, unit) in enumerate(units):
        est, true = stage1_estimate(unit, seed), highest_temperature(unit)
        errors.append(est - true)
        print(f"{key:22s} estimate {est:5.1f} degC, true {true:5.1f} degC, {est - true:+.2f}")
    e = np.asarray(errors)
    print(f"\n{len(e)} units: the estimate is {-e.min():.2f} degC low to {e.max():.2f} degC high "
          f"(std {e.std():.2f}); stage 1 refuses only a bench short by more than "
          f"REACH_EXTRAPOLATION = {REACH_EXTRAPOLATION:g} degC")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
