"""The model structures a fit can choose from: their parameters, bounds and search grids.
No ROS.

Each structure's parameters split into *gains* (the output is linear in them: solved by
linear least squares at every grid point) and *shape* parameters (time constants, dead time:
searched on a grid, then refined with the gains by ``scipy.optimize.least_squares``)::

    name       model (process_models)                        gains            shape
    fo         K / (tau s + 1)                               K                tau
    fopdt      K e^(-theta s) / (tau s + 1)                  K                tau, theta
    sopdt      K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1))   K                tau1, tau2, theta
    parallel   e^(-theta s) (K_fast/(tau_fast s + 1)         K_fast, K_slow   tau_fast, tau_slow,
                 + K_slow/(tau_slow s + 1))                                   theta

No time scale is assumed: the grids run over time constants from half a sample to the
record's length (log-spaced) and dead times from 0 to a quarter of the record.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from pt326_identification.identification.process_models import (
    NEGLIGIBLE_DEAD_TIME,
    FirstOrderModel,
    SecondOrderModel,
    TwoLagModel,
)

TAU_MIN = 1e-6
TAU_MAX_RECORDS = 10.0


@dataclass(frozen=True)
class Structure:
    name: str
    label: str
    gain_names: tuple[str, ...]
    shape_names: tuple[str, ...]
    build: Callable  # (gains, shape, sample_time) -> model

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return self.gain_names + self.shape_names

    @property
    def size(self) -> int:
        return len(self.parameter_names)

    @property
    def has_dead_time(self) -> bool:
        return "theta" in self.shape_names

    def model(self, params, sample_time: float):
        g = len(self.gain_names)
        return self.build([float(v) for v in params[:g]], [float(v) for v in params[g:]],
                          float(sample_time))

    def unit_models(self, shape, sample_time: float) -> list:
        """One model per gain, with that gain 1 and the others 0 (the linear columns)."""
        g = len(self.gain_names)
        return [self.build(list(np.eye(g)[i]), list(shape), sample_time) for i in range(g)]

    def bounds(self, longest: float) -> tuple[list[float], list[float]]:
        """Time constants > 0 and at most :data:`TAU_MAX_RECORDS` record lengths (a slower
        lag is a ramp the data cannot tell from a slower one); dead time 0..the record."""
        g = len(self.gain_names)
        lower = [-np.inf] * g + [TAU_MIN] * len(self.shape_names)
        upper = [np.inf] * g + [TAU_MAX_RECORDS * longest] * len(self.shape_names)
        if self.has_dead_time:
            lower[-1], upper[-1] = 0.0, longest  # a dead time longer than the data is unseen
        return lower, upper

    def grid(self, sample_time: float, longest: float) -> list[tuple[float, ...]]:
        taus = np.geomspace(sample_time / 2, max(longest, 2 * sample_time), 28)
        thetas = np.unique(np.r_[0.0, (np.linspace(0, 1, 24) ** 2) * longest / 4])
        if self.name == "fo":
            return [(tau,) for tau in taus]
        if self.name == "fopdt":
            return [(tau, th) for tau in taus for th in thetas]
        if self.name == "sopdt":
            ratios = (0.05, 0.2, 0.45, 0.8)
            return [(tau, r * tau, th) for tau in taus[::2] for r in ratios
                    for th in thetas[::2]]
        return [(fast, slow, th) for i, fast in enumerate(taus[::2])
                for slow in taus[::2][i + 2:] for th in thetas[::3]]


STRUCTURES = {
    "fo": Structure("fo", "first order", ("K",), ("tau",),
                    lambda g, s, ts: FirstOrderModel(g[0], s[0], 0.0)),
    "fopdt": Structure("fopdt", "first order + dead time", ("K",), ("tau", "theta"),
                       lambda g, s, ts: FirstOrderModel(g[0], s[0], s[1])),
    "sopdt": Structure("sopdt", "second order + dead time", ("K",), ("tau1", "tau2", "theta"),
                       lambda g, s, ts: SecondOrderModel(g[0], s[0], s[1], s[2])),
    "parallel": Structure("parallel", "two lags in parallel + dead time",
                          ("K_fast", "K_slow"), ("tau_fast", "tau_slow", "theta"),
                          lambda g, s, ts: TwoLagModel(g[0], s[0], g[1], s[1], s[2])),
}
#: What ``--model auto`` compares (first order without dead time is reported beside them,
#: as the paper's eq. 2 is written, but not chosen: it is FOPDT with theta = 0).
CANDIDATES = ("fopdt", "sopdt", "parallel")


def structure(name: str) -> Structure:
    try:
        return STRUCTURES[name]
    except KeyError:
        raise ValueError(f"unknown model structure {name!r}; choose from "
                         f"{', '.join(STRUCTURES)}") from None


def negligible_dead_time_as_zero(model, sample_time: float):
    """The model with a dead time below 1 % of a sample (which no sampled record can tell from
    none) set to exactly 0, so that it is reported as 0."""
    if 0 < model.theta < NEGLIGIBLE_DEAD_TIME * sample_time:
        return replace(model, theta=0.0)
    return model


def parameters_of(model) -> dict[str, float]:
    """The model's parameters by name (the structure's order)."""
    return {k: float(v) for k, v in model.as_dict().items()}
