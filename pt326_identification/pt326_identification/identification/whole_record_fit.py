"""Whole-record output-error fit of regional models to a staircase, with the state carried
across steps and regions. No ROS.

The model (:mod:`switched_response`) is simulated over the whole record from the first
sample's rest; every region has its own model of one structure (:mod:`model_structures`).
Each region's parameters are fitted on that region's samples (from each of its steps to the
next step; region of the first step: also the samples before it, which fix the initial
output), with the state carried in from the simulation of the other regions' current models;
the regions are fitted in turn until no parameter moves (block coordinate descent: a
staircase that only rises needs one pass). So a step that starts before the previous one has
settled is fitted as it is, and no parameter is biased by assuming rest.

The start: a grid over a shape (time constants, dead time) shared by all regions, with every
region's gains and the initial output solved by linear least squares at each grid point (on
at most :data:`GRID_SAMPLES` of the samples, evenly spread: the model is exact at any sample,
and the grid only picks starting points). The statistics of each region's fit (fit %,
standard errors from the Jacobian, residual whiteness) are conditional on the other regions'
models.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pt326_identification.identification.input_steps import InputStep
from pt326_identification.identification.model_structures import (
    Structure,
    negligible_dead_time_as_zero,
)
from pt326_identification.identification.output_error_fit import (
    FitError,
    ModelFit,
    Problem,
    grid_starts,
    refine,
    statistics,
)
from pt326_identification.identification.process_models import fit_percent
from pt326_identification.identification.switched_response import StepEvent, switched_response

GRID_SAMPLES = 5000
LONG_RECORD = 20_000
MAX_SWEEPS = 5
CONVERGED = 1e-6  # relative change of the cost


@dataclass(frozen=True)
class StepRecord:
    """A staircase ready to fit: the idealised steps, the outputs, and which samples belong
    to which region."""

    steps: tuple[InputStep, ...]
    regions: tuple[int, ...]  # per step
    y: np.ndarray
    sample_time: float
    u_initial: float

    @property
    def events(self) -> list[StepEvent]:
        return [StepEvent(s.index * self.sample_time, s.amplitude, r)
                for s, r in zip(self.steps, self.regions)]

    @property
    def order(self) -> list[int]:
        """The regions in the order they first appear."""
        return list(dict.fromkeys(self.regions))

    def step_samples(self, i: int) -> np.ndarray:
        s = self.steps[i]
        start = 0 if i == 0 else s.index
        stop = self.steps[i + 1].index if i + 1 < len(self.steps) else len(self.y)
        return np.arange(start, stop)

    @property
    def contiguous_regions(self) -> bool:
        return len(self.order) == len([r for i, r in enumerate(self.regions)
                                       if i == 0 or r != self.regions[i - 1]])

    def block(self, region: int) -> np.ndarray:
        return np.concatenate([self.step_samples(i) for i, r in enumerate(self.regions)
                               if r == region])


@dataclass
class RegionalFit:
    structure: str
    params: dict[int, np.ndarray]  # region -> parameter vector (the structure's order)
    models: dict[int, object]
    y_initial: float
    y_hat: np.ndarray  # the whole record
    fits: dict[int, ModelFit]  # per region, on its samples
    fit_percent: float  # the whole record
    sweeps: int


def _simulate(record: StepRecord, spec: Structure, params: dict, y0: float,
              samples: np.ndarray) -> np.ndarray:
    models = {r: spec.model(p, record.sample_time) for r, p in params.items()}
    return switched_response(models, record.events, samples * record.sample_time, y0)


def _grid(record: StepRecord, spec: Structure, starts: int) -> list[tuple[dict, float]]:
    n, ts, order = len(record.y), record.sample_time, record.order
    samples = np.unique(np.linspace(0, n - 1, min(n, GRID_SAMPLES)).round().astype(int))
    t = samples * ts
    g = len(spec.gain_names)

    def columns(shape):
        zero = spec.build([0.0] * g, list(shape), ts)
        cols = [np.ones(len(t))]
        for r in order:
            for unit in spec.unit_models(shape, ts):
                models = {q: unit if q == r else zero for q in order}
                cols.append(switched_response(models, record.events, t, 0.0))
        return np.column_stack(cols)

    longest = n * ts
    lower, upper = spec.bounds(longest)
    problem = Problem(record.y[samples], lambda p: None, columns, spec.grid(ts, longest),
                      lower, upper, offsets=1)
    out = []
    for p in grid_starts(problem, starts):
        shape = p[1 + g * len(order):]
        params = {r: np.r_[p[1 + g * i: 1 + g * (i + 1)], shape] for i, r in enumerate(order)}
        out.append((params, float(p[0])))
    return out


def _spread(samples: np.ndarray, count: int | None) -> np.ndarray:
    """At most ``count`` of ``samples``, evenly spread (None: all)."""
    if count is None or len(samples) <= count:
        return samples
    return samples[np.unique(np.linspace(0, len(samples) - 1, count).round().astype(int))]


def _block_problem(record, spec, region, params, y0, with_y0: bool,
                   count: int | None = None) -> Problem:
    samples = _spread(record.block(region), count)
    lower, upper = spec.bounds(len(record.y) * record.sample_time)

    def predict(x):
        y_init = x[0] if with_y0 else y0
        mine = x[1:] if with_y0 else x
        return _simulate(record, spec, {**params, region: mine}, y_init, samples)

    if with_y0:
        lower, upper = [-np.inf, *lower], [np.inf, *upper]
    return Problem(record.y[samples], predict, None, [], lower, upper)


def _sweep(record, spec, params: dict, y0: float) -> tuple[dict, float]:
    """Each region in turn: first on at most GRID_SAMPLES of its samples (cheap, to get
    close), then on all of them from there (the optimum is the all-samples one)."""
    params = dict(params)
    for i, region in enumerate(record.order):
        with_y0 = i == 0
        x = np.r_[y0, params[region]] if with_y0 else params[region]
        coarse = (GRID_SAMPLES,) if len(record.block(region)) > 2 * GRID_SAMPLES else ()
        for count in (*coarse, None):
            x = refine(_block_problem(record, spec, region, params, y0, with_y0, count), [x])
        if with_y0:
            y0, x = float(x[0]), x[1:]
        params[region] = x
    return params, y0


def _cost(record, spec, params: dict, y0: float) -> float:
    y_hat = _simulate(record, spec, params, y0, np.arange(len(record.y)))
    return float(np.sum((y_hat - record.y) ** 2))


def _descend(record, spec, params: dict, y0: float) -> tuple[dict, float, int]:
    """Sweeps until the whole record's cost stops falling. When every region's samples are
    one stretch of the record (a staircase that only rises, say), a region's samples depend
    only on the regions before it, all fitted already: one sweep is the optimum."""
    if record.contiguous_regions:
        params, y0 = _sweep(record, spec, params, y0)
        return params, y0, 1
    cost = _cost(record, spec, params, y0)
    for sweep in range(1, MAX_SWEEPS + 1):
        params, y0 = _sweep(record, spec, params, y0)
        new_cost = _cost(record, spec, params, y0)
        if cost - new_cost <= CONVERGED * max(cost, 1e-300):
            return params, y0, sweep
        cost = new_cost
    return params, y0, MAX_SWEEPS


def _canonical(spec, model) -> np.ndarray:
    d = model.as_dict()
    return np.array([d[k] for k in spec.parameter_names], float)


def _region_fit(record, spec, region, params, y0) -> ModelFit:
    problem = _block_problem(record, spec, region, params, y0, False)
    stats = statistics(params[region], problem, list(spec.parameter_names))
    model = spec.model(params[region], record.sample_time)
    return ModelFit(spec.name, negligible_dead_time_as_zero(model, record.sample_time), **stats)


def fit_regional(record: StepRecord, spec: Structure, starts: int | None = None) -> RegionalFit:
    """The regional models of structure ``spec`` fitted to ``record`` (see the module);
    ``starts``: grid points to descend from (default 2, one for a record longer than
    :data:`LONG_RECORD` samples, where the grid's best is already close)."""
    if not record.steps:
        raise FitError("the input never steps, so the data say nothing about the dynamics")
    if starts is None:
        starts = 1 if len(record.y) > LONG_RECORD else 2
    best = None
    for params, y0 in _grid(record, spec, starts):
        params, y0, sweeps = _descend(record, spec, params, y0)
        cost = _cost(record, spec, params, y0)
        if best is None or cost < best[0]:
            best = (cost, params, y0, sweeps)
    _, params, y0, sweeps = best
    ts = record.sample_time
    models = {r: spec.model(p, ts) for r, p in params.items()}
    params = {r: _canonical(spec, m) for r, m in models.items()}  # lags named in order
    y_hat = _simulate(record, spec, params, y0, np.arange(len(record.y)))
    fits = {r: _region_fit(record, spec, r, params, y0) for r in record.order}
    return RegionalFit(spec.name, params, {r: f.model for r, f in fits.items()}, y0, y_hat,
                       fits, fit_percent(record.y, y_hat), sweeps)


def fit_step_alone(record: StepRecord, spec: Structure, fit: RegionalFit, step: int):
    """Step ``step``'s region model refitted on that step's samples alone (the state carried
    in from ``fit``): whether a region's steps agree."""
    region = record.regions[step]
    samples = record.step_samples(step)
    lower, upper = spec.bounds(len(record.y) * record.sample_time)

    def predict(x):
        return _simulate(record, spec, {**fit.params, region: x}, fit.y_initial, samples)

    problem = Problem(record.y[samples], predict, None, [], lower, upper)
    return spec.model(refine(problem, [fit.params[region]]), record.sample_time)
