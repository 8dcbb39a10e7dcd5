"""Fit a low-order model to sampled input/output data by minimising the simulation error.

Plain Python (numpy, scipy); no ROS. The data are one or more :class:`Segment` s, each an
experiment piece with its own initial condition (the system at rest at ``u_initial`` with
output ``y_initial``). The fitted parameters minimise the sum over the segments of the
squared simulation error (output error, not one-step prediction)::

    min_p  sum_segments sum_k (y[k] - y_initial - simulate(G_p, u - u_initial)[k])^2

with ``G_p`` one of (see :mod:`process_models`)::

    "fo"     K / (tau s + 1)                               p = (K, tau)
    "fopdt"  K e^(-theta s) / (tau s + 1)                  p = (K, tau, theta)
    "sopdt"  K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1))   p = (K, tau1, tau2, theta)

No time scale is assumed (the paper's bench has 6-16 s time constants, Ljung's dryer
record sub-second ones). The search starts from a grid over the time constants (log-spaced
from half a sample to the record length) and the dead time (0 to a quarter of the longest
segment), with K solved by linear least squares at each grid point (the output is linear in
K); the best few grid points are refined by ``scipy.optimize.least_squares`` on all
parameters (bounded: time constants > 0, dead time >= 0) and the best refinement kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from .process_models import FirstOrderModel, SecondOrderModel, fit_percent, simulate

STRUCTURES = ("fo", "fopdt", "sopdt")
STRUCTURE_NAMES = {"fo": "first order", "fopdt": "first order + dead time",
                   "sopdt": "second order + dead time"}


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
    model: FirstOrderModel | SecondOrderModel
    fit_percent: float  # over all the segments fitted
    rms_error: float

    @property
    def name(self) -> str:
        return STRUCTURE_NAMES[self.structure]


def _model(structure: str, p) -> FirstOrderModel | SecondOrderModel:
    p = [float(v) for v in p]
    if structure == "fo":
        return FirstOrderModel(p[0], p[1], 0.0)
    if structure == "fopdt":
        return FirstOrderModel(p[0], p[1], p[2])
    return SecondOrderModel(p[0], p[1], p[2], p[3])


def simulate_segments(model, segments, sample_time: float) -> list[np.ndarray]:
    """The model's output for each segment, from the segment's initial condition."""
    return [simulate(model, s.u, sample_time, s.u_initial, s.y_initial) for s in segments]


def _unit_responses(structure: str, shape, segments, ts) -> np.ndarray:
    """Concatenated responses with K = 1 and zero initial output (for the linear K)."""
    model = _model(structure, (1.0, *shape))
    return np.concatenate([simulate(model, s.u, ts, s.u_initial, 0.0) for s in segments])


def _grid(structure: str, ts: float, longest: float) -> list[tuple[float, ...]]:
    taus = np.geomspace(ts / 2, max(longest, 2 * ts), 28)
    thetas = np.unique(np.r_[0.0, (np.linspace(0, 1, 24) ** 2) * longest / 4])
    if structure == "fo":
        return [(tau,) for tau in taus]
    if structure == "fopdt":
        return [(tau, th) for tau in taus for th in thetas]
    ratios = (0.05, 0.2, 0.45, 0.8)
    return [(tau, r * tau, th) for tau in taus[::2] for r in ratios for th in thetas[::2]]


def fit_model(structure: str, segments: list[Segment], sample_time: float,
              starts: int = 4) -> ModelFit:
    """Least-squares simulation-error fit of ``structure`` to ``segments``."""
    if structure not in STRUCTURES:
        raise FitError(f"unknown model structure {structure!r}; choose from "
                       f"{', '.join(STRUCTURES)}")
    if not segments:
        raise FitError("no data to fit")
    ts = float(sample_time)
    if not (ts > 0 and math.isfinite(ts)):
        raise FitError("the sample time must be a positive number")
    y = np.concatenate([s.y - s.y_initial for s in segments])
    if not np.all(np.isfinite(y)) or not all(np.all(np.isfinite(s.u)) for s in segments):
        raise FitError("the data hold non-finite values")
    scale = max(float(np.max(np.abs(y), initial=0.0)),
                *(float(np.max(np.abs(s.u), initial=0.0)) for s in segments))
    if not scale < MAX_MAGNITUDE:  # the sums of squares would overflow to inf
        raise FitError(f"the data are too large to fit (values up to {scale:.3g})")
    if not any(np.any(np.diff(s.u, prepend=s.u_initial) != 0) for s in segments):
        raise FitError("the input never changes, so the data say nothing about the dynamics")
    longest = max(len(s.u) for s in segments) * ts

    scored = []
    for shape in _grid(structure, ts, longest):
        r = _unit_responses(structure, shape, segments, ts)
        rr = float(r @ r)
        if rr <= 0:
            continue
        k = float(r @ y) / rr
        scored.append((float(np.sum((y - k * r) ** 2)), (k, *shape)))
    if not scored:
        raise FitError("no model of this structure responds to this input within the record")
    scored.sort(key=lambda c: c[0])

    lower = {"fo": [-np.inf, 1e-6], "fopdt": [-np.inf, 1e-6, 0.0],
             "sopdt": [-np.inf, 1e-6, 1e-6, 0.0]}[structure]
    upper = [np.inf] * len(lower)
    if structure != "fo":
        upper[-1] = longest  # a dead time longer than the data cannot be seen

    def residuals(p):
        return np.concatenate([yy - s.y_initial for yy, s in zip(
            simulate_segments(_model(structure, p), segments, ts), segments)]) - y

    clip_lo = [lo if np.isfinite(lo) else -np.inf for lo in lower]
    best = None
    for _, p0 in scored[:starts]:
        sol = least_squares(residuals, np.clip(p0, clip_lo, upper), bounds=(lower, upper),
                            x_scale="jac", xtol=1e-10, ftol=1e-10, max_nfev=400)
        if best is None or sol.cost < best.cost:
            best = sol
    model = _model(structure, best.x)
    y_hat = np.concatenate([yy for yy in simulate_segments(model, segments, ts)])
    y_abs = np.concatenate([s.y for s in segments])
    return ModelFit(structure, model, fit_percent(y_abs, y_hat),
                    float(np.sqrt(np.mean((y_abs - y_hat) ** 2))))
