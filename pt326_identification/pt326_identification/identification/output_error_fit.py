"""Fit a model structure to sampled data by minimising the simulation (output) error. No ROS.

The search, for any predictor that is linear in the structure's gains (and in offsets such as
the initial output) once the shape parameters (time constants, dead time) are fixed
(:mod:`model_structures`):

1. a grid over the shape parameters, the gains and offsets solved by linear least squares at
   each grid point (variable projection);
2. the best few grid points refined on all parameters by ``scipy.optimize.least_squares``
   (bounded: time constants > 0, dead time >= 0), the best refinement kept;
3. the statistics of :mod:`fit_statistics` at the optimum (standard errors from a central
   difference Jacobian, the residual's whiteness).

:func:`fit_model` applies it to one linear model over one or more :class:`Segment` s, each an
experiment piece from its own rest (the system at rest at ``u_initial`` with output
``y_initial``), simulated by the exact ZOH recursion (``lfilter``: the cost is linear in the
record's length)::

    min_p  sum_segments sum_k (y[k] - y_initial - simulate(G_p, u - u_initial)[k])^2
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from pt326_identification.identification.fit_statistics import (
    WhitenessTest,
    standard_errors,
    whiteness_test,
)
from pt326_identification.identification.model_structures import (
    STRUCTURES,
    negligible_dead_time_as_zero,
)
from pt326_identification.identification.model_structures import structure as structure_named
from pt326_identification.identification.process_models import fit_percent, simulate

STRUCTURE_NAMES = {k: s.label for k, s in STRUCTURES.items()}


#: data beyond this are no measurement of a bench, and squaring them overflows
MAX_MAGNITUDE = 1e100


class FitError(ValueError):
    """Data a model cannot be fitted to; the message says why."""


@dataclass(frozen=True)
class Segment:
    """One piece of an experiment: held inputs ``u[k]``, outputs ``y[k]`` at ``t_k``."""

    u: np.ndarray
    y: np.ndarray
    u_initial: float
    y_initial: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "u", np.asarray(self.u, dtype=float))
        object.__setattr__(self, "y", np.asarray(self.y, dtype=float))
        if len(self.u) != len(self.y) or len(self.u) < 3:
            raise FitError("a segment needs u and y of the same length, at least 3 samples")


@dataclass(frozen=True)
class ModelFit:
    structure: str
    model: object  # a process_models model
    fit_percent: float  # on the samples fitted
    rms_error: float
    std_errors: dict[str, float] = field(default_factory=dict)
    whiteness: WhitenessTest | None = None
    samples: int = 0

    @property
    def name(self) -> str:
        return STRUCTURE_NAMES[self.structure]

    @property
    def parameters(self) -> int:
        return structure_named(self.structure).size


@dataclass(frozen=True)
class Problem:
    """What the search needs: the data, a predictor, and its linear columns."""

    y: np.ndarray
    predict: Callable[[np.ndarray], np.ndarray]  # full parameter vector -> y_hat
    columns: Callable[[tuple], np.ndarray]  # shape parameters -> (N, offsets + gains)
    grid: list[tuple]
    lower: list[float]
    upper: list[float]
    offsets: int = 0  # linear parameters before the gains (e.g. the initial output)


def grid_starts(problem: Problem, count: int) -> list[np.ndarray]:
    """The ``count`` best grid points, each with its least-squares gains."""
    scored = []
    for shape in problem.grid:
        m = problem.columns(shape)
        if not np.all(np.isfinite(m)) or not np.any(m[:, problem.offsets:]):
            continue
        lin, *_ = np.linalg.lstsq(m, problem.y, rcond=None)
        scored.append((float(np.sum((problem.y - m @ lin) ** 2)), np.r_[lin, shape]))
    if not scored:
        raise FitError("no model of this structure responds to this input within the record")
    scored.sort(key=lambda c: c[0])
    return [p for _, p in scored[:count]]


def refine(problem: Problem, starts: list[np.ndarray]) -> np.ndarray:
    """``least_squares`` from each start; the best solution's parameters."""
    lower, upper = np.array(problem.lower, float), np.array(problem.upper, float)

    def residuals(p):
        return problem.predict(p) - problem.y

    best = None
    for p0 in starts:
        x0 = np.clip(p0, lower, upper)
        x0 = np.where((x0 == lower) & np.isfinite(lower) & (lower > 0), lower * 1.001, x0)
        try:
            sol = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac",
                                xtol=1e-10, ftol=1e-10, max_nfev=400)
        except ValueError:  # the model's response left the finite numbers from this start
            continue
        if best is None or sol.cost < best.cost:
            best = sol
    if best is None:
        raise FitError("the fit diverged from every start (the model's response became "
                       "non-finite): the data do not look like a step response of this "
                       "structure")
    return best.x


def jacobian(predict: Callable, p: np.ndarray, lower) -> np.ndarray:
    """Central differences (forward at a lower bound) of the prediction."""
    cols = []
    for i, v in enumerate(p):
        h = 1e-6 * max(abs(v), 1e-3)
        up = p.copy()
        up[i] = v + h
        down = p.copy()
        if v - h < lower[i]:
            cols.append((predict(up) - predict(p)) / h)
            continue
        down[i] = v - h
        cols.append((predict(up) - predict(down)) / (2 * h))
    return np.column_stack(cols)


def statistics(params: np.ndarray, problem: Problem, names: list[str]) -> dict:
    """fit %, RMS error, standard errors by parameter name, whiteness of the residual."""
    y_hat = problem.predict(params)
    residual = problem.y - y_hat
    se = standard_errors(jacobian(problem.predict, params, problem.lower), residual)
    return dict(fit_percent=fit_percent(problem.y, y_hat),
                rms_error=float(np.sqrt(np.mean(residual ** 2))),
                std_errors={k: float(v) for k, v in zip(names, se)},
                whiteness=whiteness_test(residual, signal_std=float(np.std(problem.y))),
                samples=len(residual))


def canonical_parameters(name: str, model) -> np.ndarray:
    """The parameter vector of a built model, in the structure's order (a model may rename
    its lags: the slower lag of SOPDT is tau1, the faster of the parallel pair tau_fast)."""
    d = model.as_dict()
    return np.array([d[k] for k in structure_named(name).parameter_names], float)


def check_data(segments: list[Segment], sample_time: float) -> None:
    if not segments:
        raise FitError("no data to fit")
    if not (sample_time > 0 and math.isfinite(sample_time)):
        raise FitError("the sample time must be a positive number")
    if not all(np.all(np.isfinite(s.y)) and np.all(np.isfinite(s.u)) for s in segments):
        raise FitError("the data hold non-finite values")
    scale = max(max(float(np.max(np.abs(s.y), initial=0.0)),
                    float(np.max(np.abs(s.u), initial=0.0))) for s in segments)
    if not scale < MAX_MAGNITUDE:  # the sums of squares would overflow to inf
        raise FitError(f"the data are too large to fit (values up to {scale:.3g})")
    if not any(np.any(np.diff(s.u, prepend=s.u_initial) != 0) for s in segments):
        raise FitError("the input never changes, so the data say nothing about the dynamics")


def fit_model(name: str, segments: list[Segment], sample_time: float,
              starts: int | None = None) -> ModelFit:
    """Least-squares simulation-error fit of structure ``name`` to ``segments``, refined
    from the ``starts`` best grid points (default 4; 2 for the two parallel lags, whose
    refinements are long and land together)."""
    starts = starts or (2 if name == "parallel" else 4)
    try:
        spec = structure_named(name)
    except ValueError as exc:
        raise FitError(str(exc)) from None
    ts = float(sample_time)
    check_data(segments, ts)
    y = np.concatenate([s.y - s.y_initial for s in segments])
    longest = max(len(s.u) for s in segments) * ts

    def run(model) -> np.ndarray:
        return np.concatenate([simulate(model, s.u, ts, s.u_initial, 0.0) for s in segments])

    def columns(shape):
        return np.column_stack([run(m) for m in spec.unit_models(shape, ts)])

    def predict(p):
        return run(spec.model(p, ts))

    lower, upper = spec.bounds(longest)
    problem = Problem(y, predict, columns, spec.grid(ts, longest), lower, upper)
    best = refine(problem, grid_starts(problem, starts))
    model = spec.model(best, ts)
    params = canonical_parameters(name, model)
    stats = statistics(params, problem, list(spec.parameter_names))
    model = negligible_dead_time_as_zero(model, ts)
    y_abs = np.concatenate([s.y for s in segments])
    stats["fit_percent"] = fit_percent(y_abs, predict(params) + (y_abs - y))
    return ModelFit(name, model, **stats)


def simulate_segments(model, segments, sample_time: float) -> list[np.ndarray]:
    """The model's output for each segment, from the segment's initial condition."""
    return [simulate(model, s.u, sample_time, s.u_initial, s.y_initial) for s in segments]
