"""Commissioning's identification experiment, in two stages. Plain Python; no ROS.

1. **Safe on any unit**: 0 -> 1 -> 2 V (designed on the paper's bench at the ambient
   measured; no unit of the family gets near the trip limit at 2 V), then a first fit.
2. **The rest, predicted from the bench itself**: the paper's bench scaled to the first fit
   (its rise and time constant at 2 V) is the prior of the continuation (3 V, the heater's
   limit, the fall to 1 V and to 0 V), designed from where stage 1 left the bench with a
   smaller safety factor (:data:`STAGE2_SAFETY`): the prior is now this bench's.

``run(levels, durations)`` runs a continuation of held inputs on the bench and returns what
it held and measured (``u_applied``, ``temperature``, one value per sample); the bench keeps
its state between the calls. ``hold(fn, *args)`` runs the computations after each stage (the
first fit and the continuation's design, the final fit): on a bench in real time it keeps
sampling meanwhile, holding the stage's last level (:meth:`.pacing.PacedBench.hold_while`),
and ``run`` returns those samples with the next stage's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pt326_identification.identification.experiment_design import (
    FALLING,
    ExperimentDesign,
    design_experiment,
)
from pt326_identification.identification.heater_fit import HeaterFit, fit_heater_model
from pt326_identification.identification.heater_model import HeaterModel, model_of_plant
from pt326_sim.facts import REGION_BOUNDS, SAMPLE_TIME

STAGE1_LEVELS = REGION_BOUNDS  # 1 V, 2 V: the paper's region bounds
STAGE1_HOLD = 1.5  # time constants of the prior
STAGE2_SAFETY = (1.1, 0.85)


@dataclass(frozen=True)
class IdentificationExperiment:
    design: ExperimentDesign  # the whole schedule (stage 1 as its prefix)
    stage1_samples: int
    u: np.ndarray  # what the bench held
    y: np.ndarray  # degC
    fit: HeaterFit
    first_fit: HeaterFit

    @property
    def tied_top(self) -> bool:
        """The top level only a pulse: its time constant tied in the fit (the design's)."""
        return self.design.tied_top


def paper_prior(ambient: float) -> HeaterModel:
    """The paper's bench (the simulated default) at the ambient measured."""
    from pt326_sim.plant import PlantParams
    return replace(model_of_plant(PlantParams()), ambient=float(ambient))


def scaled_prior(first: HeaterModel, paper: HeaterModel, level: float = 2.0) -> HeaterModel:
    """The paper's bench with the first fit's ambient, rise and time constant at ``level``."""
    rise = float(first.steady_rise(level) / paper.steady_rise(level))
    tau = float(first.time_constant(level) / paper.time_constant(level))
    return replace(paper.scaled(rise, tau), ambient=first.ambient,
                   sensor_lag=first.sensor_lag, transport_delay=first.transport_delay)


def run_identification_experiment(run: Callable, ambient: float,
                                  highest_temperature: float = 70.0,
                                  sample_time: float = SAMPLE_TIME,
                                  progress: Callable[[str], None] | None = None,
                                  hold: Callable | None = None,
                                  ) -> IdentificationExperiment:
    ts = float(sample_time)
    say = progress or (lambda line: None)
    paper = paper_prior(ambient)
    stage1 = design_experiment(paper, highest_temperature, ts, hold=STAGE1_HOLD,
                               rising=STAGE1_LEVELS, falling=(), require_regions=False)
    say(f"stage 1: {stage1.describe()}")
    u1, y1 = run(stage1.levels, stage1.durations)
    hold = hold or (lambda fn, *args: fn(*args))
    first, prior, design = hold(continuation, u1, y1, ts, ambient, highest_temperature, stage1)
    n1 = len(stage1.levels)
    say(f"stage 2: {design.describe()}")
    u2, y2 = run(design.levels[n1:], design.durations[n1:])
    u, y = np.r_[u1, u2], np.r_[y1, y2]
    fit = hold(final_fit, u, y, ts, prior.input_max, design.tied_top)
    return IdentificationExperiment(design, len(u1), u, y, fit, first)


def final_fit(u, y, ts: float, input_max: float, tied: bool) -> HeaterFit:
    """After stage 2: the whole record's fit."""
    return fit_heater_model(u, y, ts, input_max=input_max, tie_top_time_constant=tied)


def continuation(u1, y1, ts: float, ambient: float, highest_temperature: float,
                 stage1: ExperimentDesign) -> tuple[HeaterFit, HeaterModel, ExperimentDesign]:
    """Between the stages: the first fit, the prior scaled to it, the whole design."""
    first = fit_heater_model(u1, y1, ts)
    prior = scaled_prior(first.model, paper_prior(ambient))
    return first, prior, design_experiment(prior, highest_temperature, ts, falling=FALLING,
                                           prefix=(stage1.levels, stage1.durations),
                                           safety=STAGE2_SAFETY)
