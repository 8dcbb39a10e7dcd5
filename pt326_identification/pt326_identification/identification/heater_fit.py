"""Fit the heater model (:mod:`heater_model`) to a whole record by output error, with standard
errors. Plain Python (numpy, scipy); no ROS.

The record: held inputs ``u[k]`` (DAQ volts) and temperatures ``y[k]`` (degC) at
``t_k = k Ts``, from rest at ambient with the heater at 0 V (``commission``'s pre-checks
make sure). The model's knots are the levels the input holds (0 V included), so every knot's
rise and time constant is seen by a step that ends there; its parameters (ambient, rise and
time constant per knot, sensor lag, transport delay) minimise::

    sum_k (y[k] - model(u)[k])^2            (scipy.optimize.least_squares, bounded)

over the whole record, simulated from the first sample with the state carried through every
step (no step needs to settle). Start: the ambient from the first samples, each knot's rise
from the last sample before the input leaves it, every time constant at a common value
chosen on a short grid. Then the statistics of ``fit_statistics`` (fit %, covariance and
standard errors from the Jacobian at the optimum, residual whiteness judged against the
measurement noise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pt326_identification.identification.fit_statistics import (
    WhitenessTest,
    covariance,
    whiteness_test,
)
from pt326_identification.identification.heater_model import HeaterModel
from pt326_identification.identification.output_error_fit import FitError, jacobian
from pt326_identification.identification.process_models import fit_percent

TAU_GRID = (3.0, 6.0, 12.0, 24.0)  # s: the common start of every time constant
BOUNDS = {"tau": (0.05, 1000.0), "sensor_lag": (0.01, 10.0), "delay": (0.0, 5.0)}


@dataclass(frozen=True)
class HeaterFit:
    model: HeaterModel
    std_errors: dict[str, float]
    covariance: np.ndarray | None  # in the order of model.parameter_names
    fit_percent: float
    rms_error: float  # degC
    whiteness: WhitenessTest
    samples: int
    y_hat: np.ndarray

    def relative_error(self, name: str) -> float:
        value = dict(zip(self.model.parameter_names, self.model.vector()))[name]
        return self.std_errors[name] / abs(value) if value else math.inf

    def as_dict(self) -> dict:
        m = self.model
        return {"structure": "heater model: input-scheduled time constant, steady-state map "
                             "(PCHIP at the knots), sensor lag, transport delay",
                "ambient_degC": m.ambient, "knots_V": list(m.knots), "rise_degC": list(m.rise),
                "time_constants_s": list(m.time_constants), "sensor_lag_s": m.sensor_lag,
                "transport_delay_s": m.transport_delay, "input_max_V": m.input_max,
                "std_errors": dict(self.std_errors), "fit_percent": self.fit_percent,
                "rms_error_degC": self.rms_error, "samples": self.samples,
                "residual_whiteness": self.whiteness.as_dict()}


def held_levels(u: np.ndarray, tolerance: float = 1e-6) -> tuple[float, ...]:
    """The distinct levels an input holds, 0 V first (the knots of the model)."""
    levels = sorted({0.0, *(round(float(v), 6) for v in np.unique(u))})
    out = [levels[0]]
    for v in levels[1:]:
        if v - out[-1] > tolerance:
            out.append(v)
    return tuple(out)


def _start(u, y, knots, input_max, ts) -> HeaterModel:
    ambient = float(np.mean(y[:max(1, min(10, np.argmax(u != u[0]) or 1))]))
    rise = []
    for level in knots:
        held = np.flatnonzero(np.isclose(u, level))
        if level == 0.0 or not len(held):
            rise.append(0.0 if level == 0.0 else (rise[-1] if rise else 0.0))
            continue
        # the last sample of each stretch at this level (y answers u one sample later)
        ends = held[np.r_[np.diff(held) > 1, True]]
        rise.append(max(0.0, float(np.max(y[np.minimum(ends + 1, len(y) - 1)])) - ambient))
    rise = np.maximum.accumulate(rise)
    return HeaterModel(ambient, knots, tuple(rise), (10.0,) * len(knots), 0.4, 0.1, input_max)


def _grid_start(start: HeaterModel, residuals, free, k: int) -> np.ndarray:
    """The start's vector with every time constant at the best of :data:`TAU_GRID`."""
    best = None
    for tau in TAU_GRID:
        p0 = start.vector()
        p0[k:2 * k] = tau
        cost = float(np.sum(residuals(p0[free]) ** 2))
        if best is None or cost < best[0]:
            best = (cost, p0)
    return best[1]


def fit_heater_model(u, y, sample_time: float, knots: tuple[float, ...] | None = None,
                     input_max: float = 4.0, noise_std: float | None = None,
                     tie_top_time_constant: bool = False) -> HeaterFit:
    """The heater model fitted to the record (see the module); ``noise_std``: the
    measurement noise (degC) the whiteness is judged against (default: estimated from the
    residual's sample-to-sample differences); ``tie_top_time_constant``: the top knot's time
    constant is the one below it (when the top level was only a pulse, too short to tell
    its time constant from its rise: the pulse then fixes the rise)."""
    u, y = np.asarray(u, float), np.asarray(y, float)
    ts = float(sample_time)
    if len(u) != len(y) or len(u) < 20:
        raise FitError("the record needs u and y of the same length, at least 20 samples")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise FitError("the record holds non-finite values")
    if not (ts > 0 and math.isfinite(ts)):
        raise FitError("the sample time must be a positive number")
    knots = tuple(knots) if knots is not None else held_levels(u)
    if len(knots) < 2:
        raise FitError("the input never leaves 0 V: nothing to identify")
    start = _start(u, y, knots, input_max, ts)
    k = len(knots)
    lower = np.r_[-np.inf, np.zeros(k - 1), np.full(k, BOUNDS["tau"][0]),
                  BOUNDS["sensor_lag"][0], BOUNDS["delay"][0]]
    upper = np.r_[np.inf, np.full(k - 1, np.inf), np.full(k, BOUNDS["tau"][1]),
                  BOUNDS["sensor_lag"][1], BOUNDS["delay"][1]]

    free = np.ones(len(lower), bool)
    if tie_top_time_constant and k > 2:
        free[2 * k - 1] = False  # tau@top follows tau of the knot below

    def full(q):
        p = np.empty(len(free))
        p[free] = q
        if not free[2 * k - 1]:
            p[2 * k - 1] = p[2 * k - 2]
        return p

    def predict(q):
        return start.with_vector(full(q)).simulate(u, ts)

    def residuals(p):
        return predict(p) - y

    best = _grid_start(start, residuals, free, k)
    lower, upper = lower[free], upper[free]
    try:
        sol = least_squares(residuals, np.clip(best[free], lower, upper), bounds=(lower, upper),
                            x_scale="jac", xtol=1e-10, ftol=1e-10, max_nfev=2000)
    except ValueError as exc:
        raise FitError(f"the heater model's fit diverged: {exc}") from None
    q = sol.x
    model = start.with_vector(full(q))
    y_hat = predict(q)
    residual = y - y_hat
    cov_free = covariance(jacobian(predict, q, lower), residual)
    names = model.parameter_names
    cov = None
    if cov_free is not None:  # a tied parameter shares its partner's (co)variance
        index = np.cumsum(free) - 1
        index[~free] = index[2 * k - 2]
        cov = cov_free[np.ix_(index, index)]
    se = (np.full(len(names), math.inf) if cov is None else
          np.where(np.diag(cov) >= 0, np.sqrt(np.abs(np.diag(cov))), math.inf))
    return HeaterFit(model, {n: float(v) for n, v in zip(names, se)}, cov,
                     fit_percent(y, y_hat), float(np.sqrt(np.mean(residual ** 2))),
                     whiteness_test(residual, noise_std=noise_std,
                                    signal_std=float(np.std(y))), len(y), y_hat)
