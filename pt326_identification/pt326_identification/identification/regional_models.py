"""Regional models from a staircase (the paper's section III), fitted on the whole record.
No ROS.

The steps and regions are those of :mod:`input_steps`; every structure asked for is fitted by
:mod:`regional_fit` (one model per region, the state carried across steps and regions, so an
unsettled staircase gives unbiased models). With several candidate structures, the one with
the best whole-record fit after a penalty per parameter wins (:mod:`fit_statistics`); first
order without dead time is reported beside them (the paper's form of eq. 2) but not chosen.

Warnings (things that make a model doubtful; ``tune`` refuses a model that has them unless
told ``--force``): a poor fit (below ``min_fit``) of the chosen structure; FOPDT (what
``tune`` designs with) far worse than the chosen structure; a step spanning a region bound;
a region's steps disagreeing (K or tau more than 25 % apart when fitted one by one: the
dynamics depend on the level or the direction); a region without a step. Notes (information):
steps held shorter than ``theta + 4 tau`` (no bias here, as the state is carried, but K rests
on the part seen: its standard error says how well), the residual whiteness test.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from pt326_identification.cli_support import InputError
from pt326_identification.identification.fit_statistics import choose_structure
from pt326_identification.identification.input_steps import (
    MIN_STEP_SAMPLES,
    InputStep,
    find_steps,
    region_name,
    region_of_level,
)
from pt326_identification.identification.model_structures import CANDIDATES, structure
from pt326_identification.identification.output_error_fit import FitError, ModelFit
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.whole_record_fit import (
    RegionalFit,
    StepRecord,
    fit_regional,
    fit_step_alone,
)
from pt326_sim.facts import REGION_BOUNDS

DEFAULT_BOUNDS = REGION_BOUNDS
DEFAULT_MIN_FIT = 80.0
SETTLED_TIME_CONSTANTS = 4.0  # 1 - e^-4 = 98 % of the final value
FOPDT_FLAG_POINTS = 5.0  # FOPDT this much worse than the chosen structure is flagged
DISAGREEMENT = 0.25
LONG_FIT_SAMPLES = 20_000  # print a progress line per structure above this


class IdentificationError(InputError):
    """A recording that cannot be identified as asked; the message says why."""


@dataclass
class RegionModels:
    """What one region gave."""

    index: int  # 0 = region I
    lower: float | None  # region bounds on the input (None: open)
    upper: float | None
    steps: list[InputStep]
    fits: dict[str, ModelFit]
    initial_outputs: list[float]  # the model's steady output before each step
    input_range: tuple[float, float]
    output_range: tuple[float, float]
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    chosen: str = "fopdt"

    @property
    def name(self) -> str:
        return region_name(self.index)

    @property
    def operating_point(self) -> tuple[float, float]:
        return (sum(self.input_range) / 2, sum(self.output_range) / 2)

    def condition(self) -> str:
        if self.lower is None and self.upper is None:
            return "all u"
        if self.lower is None:
            return f"u < {self.upper:g}"
        if self.upper is None:
            return f"u >= {self.lower:g}"
        return f"{self.lower:g} <= u < {self.upper:g}"


@dataclass
class StepModels:
    regions: list[RegionModels]
    chosen: str
    why: str
    fits: dict[str, RegionalFit]  # by structure: the whole-record fits
    bounds: tuple[float, ...]  # as given
    written_bounds: list[float]  # between the regions that have models
    warnings: list[str] = field(default_factory=list)  # about the whole record
    notes: list[str] = field(default_factory=list)


def step_record(record: RecordedData, bounds, threshold: float | None) -> StepRecord:
    steps = find_steps(record.u, threshold)
    if not steps:
        raise IdentificationError(f"{record.source}: the input never steps; nothing to identify")
    regions = tuple(region_of_level(s.mid_level, bounds) for s in steps)
    return StepRecord(tuple(steps), regions, record.y, record.sample_time, steps[0].before)


def _fit_all(record: RecordedData, steps: StepRecord, names, progress) -> dict:
    fits = {}
    for name in names:
        t0 = time.perf_counter()
        long = len(record) > LONG_FIT_SAMPLES
        if long and progress:
            progress(f"  fitting {name} on {len(record):,} samples ...")
        try:
            fits[name] = fit_regional(steps, structure(name))
        except FitError as exc:
            raise IdentificationError(f"{name}: {exc}") from None
        if long and progress:
            progress(f"  ... {name} done in {time.perf_counter() - t0:.1f} s")
    return fits


def _choose(fits: dict, names) -> tuple[str, str]:
    candidates = [n for n in names if n in CANDIDATES] or list(names)
    if len(candidates) == 1:
        return candidates[0], f"{candidates[0]} (the only structure asked for)"
    return choose_structure({n: (fits[n].fit_percent, structure(n).size) for n in candidates})


def _steady_outputs(steps: StepRecord, fit: RegionalFit) -> list[float]:
    """The model's steady output before each step (at rest at the step's start level)."""
    y, out = fit.y_initial, []
    for s, r in zip(steps.steps, steps.regions):
        out.append(y)
        y += float(fit.models[r].gain) * s.amplitude
    return out


def identify_steps(record: RecordedData, bounds=DEFAULT_BOUNDS, structures=("fo", *CANDIDATES),
                   min_fit: float = DEFAULT_MIN_FIT, step_threshold: float | None = None,
                   progress=None) -> StepModels:
    """Per region, the models of every structure in ``structures`` (see the module)."""
    bounds = tuple(float(b) for b in bounds)
    if any(b2 <= b1 for b1, b2 in zip(bounds, bounds[1:])):
        raise IdentificationError(f"region bounds must increase, got {list(bounds)}")
    record, trimmed = _without_a_last_short_step(record, step_threshold)
    steps = step_record(record, bounds, step_threshold)
    fits = _fit_all(record, steps, structures, progress)
    chosen, why = _choose(fits, structures)
    main = fits[chosen]
    steady = _steady_outputs(steps, main)
    present = steps.order
    regions = [_region(record, steps, fits, chosen, steady, r, bounds, min_fit)
               for r in sorted(present)]
    written, warnings, notes = _written_bounds(bounds, sorted(present), record)
    return StepModels(regions, chosen, why, fits, bounds, written, warnings, trimmed + notes)


def _without_a_last_short_step(record: RecordedData, threshold) -> tuple[RecordedData, list]:
    """The record without a step in its last few samples (the heater switched off as the
    recording stopped: fewer than MIN_STEP_SAMPLES samples say nothing about it)."""
    steps = find_steps(record.u, threshold)
    if not steps or steps[-1].samples >= MIN_STEP_SAMPLES or steps[-1].index < MIN_STEP_SAMPLES:
        return record, []
    last = steps[-1]
    cut = dataclasses.replace(record, t=record.t[:last.index], u=record.u[:last.index],
                              y=record.y[:last.index],
                              lines=None if record.lines is None else record.lines[:last.index])
    return cut, [f"the last step {last.before:g} -> {last.after:g} at {record.t[last.index]:g} s "
                 f"lasts {last.samples} sample(s): left out with the samples after it"]


def identify_regions(record: RecordedData, bounds=DEFAULT_BOUNDS, structures=("fo", "fopdt"),
                     min_fit: float = DEFAULT_MIN_FIT,
                     step_threshold: float | None = None) -> list[RegionModels]:
    """The regions of :func:`identify_steps` (a shorter call for a list of regions)."""
    return identify_steps(record, bounds, structures, min_fit, step_threshold).regions


def _region(record, steps: StepRecord, fits, chosen, steady, r, bounds, min_fit):
    edges = [None, *bounds, None]
    mine = [i for i, q in enumerate(steps.regions) if q == r]
    region_steps = [steps.steps[i] for i in mine]
    y_before = [steady[i] for i in mine]
    k = float(fits[chosen].models[r].gain)
    y_after = [y0 + k * s.amplitude for y0, s in zip(y_before, region_steps)]
    levels = [v for s in region_steps for v in (s.before, s.after)]
    region = RegionModels(r, edges[r], edges[r + 1], region_steps,
                          {n: f.fits[r] for n, f in fits.items()}, y_before,
                          (min(levels), max(levels)),
                          (min(y_before + y_after), max(y_before + y_after)), chosen=chosen)
    region.warnings += _span_warnings(record, region_steps, bounds, region.name)
    region.warnings += _quality_warnings(region, min_fit)
    if len(mine) > 1:
        region.warnings += _disagreement(record, steps, fits[chosen], mine)
    region.notes += _settling_notes(record, region_steps, fits[chosen].models[r])
    if region.fits[chosen].whiteness.structure_above_noise:  # else it would always fire
        region.notes.append(f"{chosen}: {region.fits[chosen].whiteness.describe()}")
    return region


def _span_warnings(record, region_steps, bounds, name) -> list[str]:
    out = []
    for step in region_steps:
        low, high = sorted((step.before, step.after))
        crossed = [b for b in bounds if low < b < high]
        if crossed:
            out.append(f"the step {step.before:g} -> {step.after:g} at {record.t[step.index]:g} "
                       f"s spans the region bound(s) {crossed}; it is fitted in region {name} "
                       "by its mid-level")
    return out


def _quality_warnings(region: RegionModels, min_fit: float) -> list[str]:
    out = []
    best = region.fits[region.chosen]
    if not best.fit_percent >= min_fit:
        out.append(f"poor {best.name} fit: {best.fit_percent:.1f} % (< {min_fit:g} %, --min-fit)")
    fopdt = region.fits.get("fopdt")
    if fopdt is not None and region.chosen != "fopdt" and (
            best.fit_percent - fopdt.fit_percent >= FOPDT_FLAG_POINTS
            or not fopdt.fit_percent >= min_fit):
        out.append(f"FOPDT fits {fopdt.fit_percent:.1f} % against {best.fit_percent:.1f} % for "
                   f"{best.name}: one lag with dead time misses part of these dynamics, and tune "
                   "designs its start on FOPDT")
    return out


def _settling_notes(record, region_steps, model) -> list[str]:
    out = []
    tau = model.slowest_time_constant
    needed = model.theta + SETTLED_TIME_CONSTANTS * tau
    for step in region_steps:
        held = (step.end - step.index) * record.sample_time
        if held < needed:
            seen = 100 * (1 - math.exp(-max(held - model.theta, 0) / tau))
            out.append(f"the step {step.before:g} -> {step.after:g} at "
                       f"{record.t[step.index]:g} s was held {held:.4g} s, less than theta + 4 "
                       f"tau = {needed:.4g} s: it had not settled (about {seen:.0f} % of its final "
                       "value seen); the "
                       "whole-record fit carries the state, so this biases nothing, but K rests "
                       "on the part seen (see its standard error)")
    return out


def _disagreement(record, steps: StepRecord, fit: RegionalFit, mine) -> list[str]:
    """A warning when a region's steps, fitted one by one (the chosen structure, the state
    carried in), give gains (or, for one dominant lag, time constants) more than 25 % apart."""
    spec = structure(fit.structure)
    single = [(steps.steps[i], fit_step_alone(steps, spec, fit, i)) for i in mine]
    ks = [abs(m.K) for _, m in single]
    taus = [m.slowest_time_constant for _, m in single]
    compare_taus = fit.structure != "parallel"  # two lags trade their time constants
    if max(ks) <= (1 + DISAGREEMENT) * min(ks) and (
            not compare_taus or max(taus) <= (1 + DISAGREEMENT) * min(taus)):
        return []
    each = "; ".join(f"{s.before:g} -> {s.after:g} at {record.t[s.index]:g} s: K {m.K:.3g}"
                     + (f", tau {m.slowest_time_constant:.3g} s" if compare_taus else "")
                     for s, m in single)
    return [f"the region's steps disagree ({each}): the dynamics depend on the level or the "
            "direction within the region, so one model fits them only on average"]


def _written_bounds(bounds, present: list[int], record):
    """The bounds between the regions that have models (what the controller switches on),
    a warning for regions without a step between others, a note when there is one region."""
    missing = [region_name(r) for r in range(len(bounds) + 1) if r not in present]
    written = [bounds[a] for a, b in zip(present, present[1:])]
    warnings, notes = [], []
    if missing and len(present) > 1:
        warnings.append(f"no step in region(s) {', '.join(missing)} (--bounds "
                        f"{' '.join(f'{b:g}' for b in bounds)}): no model there; the models "
                        "written switch at " + (", ".join(f"{b:g}" for b in written)) +
                        ", so a neighbour's model stands in for it")
    elif missing:
        lo, hi = float(np.min(record.u)), float(np.max(record.u))
        notes.append(f"all steps are in region {region_name(present[0])} (input "
                        f"{lo:g}..{hi:g}, --bounds {' '.join(f'{b:g}' for b in bounds)}): one "
                        "model for all inputs is written (no region bounds)")
    return written, warnings, notes
