"""Low-order process models of the PT326 and their exact sampled responses. No ROS.

Three structures, as identification texts name them::

    first order (FO)                     G(s) = K / (tau s + 1)
    first order plus dead time (FOPDT)   G(s) = K e^(-theta s) / (tau s + 1)
    second order plus dead time (SOPDT)  G(s) = K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1))

Sampling convention (the driver's): ``u[k]`` is held over ``[t_k, t_k + Ts)`` (zero-order
hold) and ``y[k]`` is measured at ``t_k``, so ``y[k]`` depends on ``u[0..k-1]`` only.

Simulation is exact for such inputs at any (fractional) dead time: writing the input as steps
``du[j] = u[j] - u[j-1]`` at ``t_j``, the output is the superposition of step responses::

    y[k] = y_initial + sum_j du[j] h(t_k - t_j),   h = the model's step response
    FOPDT: h(t) = K (1 - exp(-(t - theta)/tau))                            for t > theta
    SOPDT: h(t) = K (1 - (tau1 e^(-t'/tau1) - tau2 e^(-t'/tau2)) / (tau1 - tau2)),  t' = t - theta

a discrete convolution of ``du`` with ``h`` sampled at ``m Ts`` (``u[-1] = u_initial``: the
system is at rest at that input before the record starts).

For control design, :meth:`FirstOrderModel.discrete` gives the exact ZOH transfer function
with the dead time ``theta = n Ts + phi`` (``0 <= phi < Ts``), the modified z-transform::

    G(z) = (b1 z + b2) / (z^(n+1) (z - a)),   a  = exp(-Ts/tau),
                                               b1 = K (1 - exp(-(Ts - phi)/tau)),
                                               b2 = K (exp(-(Ts - phi)/tau) - a)

which is ``control.c2d(K/(tau s + 1), Ts, 'zoh')`` for ``theta = 0``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np


@dataclass(frozen=True)
class FirstOrderModel:
    """K e^(-theta s) / (tau s + 1); ``theta = 0`` is the paper's first-order model (eq. 2)."""

    K: float
    tau: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.K, self.tau, self.theta)):
            raise ValueError("model parameters must be finite")
        if self.tau <= 0 or self.theta < 0:
            raise ValueError(f"need tau > 0 and theta >= 0, got tau={self.tau}, "
                             f"theta={self.theta}")

    def step_response(self, t) -> np.ndarray:
        """Response to a unit step at t = 0 (from rest), at times ``t`` (s)."""
        s = np.maximum(np.asarray(t, dtype=float) - self.theta, 0.0)
        return self.K * -np.expm1(-s / self.tau)

    def transfer_function(self) -> control.TransferFunction:
        """The delay-free part K / (tau s + 1) (the dead time is ``theta``)."""
        return control.tf([self.K], [self.tau, 1.0])

    def discrete(self, sample_time: float) -> control.TransferFunction:
        """Exact ZOH discretisation including the dead time (modified z-transform)."""
        ts = float(sample_time)
        n = int(math.floor(self.theta / ts + 1e-9))
        phi = max(0.0, self.theta - n * ts)
        a = math.exp(-ts / self.tau)
        b1 = self.K * -math.expm1(-(ts - phi) / self.tau)
        b2 = self.K * (math.exp(-(ts - phi) / self.tau) - a)
        if abs(b2) <= 1e-12 * abs(b1):  # dead time a whole number of samples
            return control.tf([b1], np.polymul([1.0, -a], np.r_[1.0, np.zeros(n)]), ts)
        return control.tf([b1, b2], np.polymul([1.0, -a], np.r_[1.0, np.zeros(n + 1)]), ts)

    def describe(self) -> str:
        delay = f" e^(-{self.theta:.3g}s)" if self.theta > 0 else ""
        return f"{self.K:.3g}{delay} / ({self.tau:.3g}s + 1)"

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SecondOrderModel:
    """K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1)), tau1 >= tau2 (overdamped)."""

    K: float
    tau1: float
    tau2: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        if not all(math.isfinite(v) for v in (self.K, self.tau1, self.tau2, self.theta)):
            raise ValueError("model parameters must be finite")
        if self.tau1 <= 0 or self.tau2 <= 0 or self.theta < 0:
            raise ValueError("need tau1, tau2 > 0 and theta >= 0")
        if self.tau2 > self.tau1:  # one model, one name: the slower lag is tau1
            t1, t2 = self.tau2, self.tau1
            object.__setattr__(self, "tau1", t1)
            object.__setattr__(self, "tau2", t2)

    def step_response(self, t) -> np.ndarray:
        s = np.maximum(np.asarray(t, dtype=float) - self.theta, 0.0)
        t1, t2 = self.tau1, self.tau2
        if abs(t1 - t2) <= 1e-9 * t1:  # double pole: K (1 - (1 + s/tau) e^(-s/tau))
            return self.K * (1.0 - (1.0 + s / t1) * np.exp(-s / t1))
        return self.K * (1.0 - (t1 * np.exp(-s / t1) - t2 * np.exp(-s / t2)) / (t1 - t2))

    def transfer_function(self) -> control.TransferFunction:
        return control.tf([self.K], np.polymul([self.tau1, 1.0], [self.tau2, 1.0]))

    def describe(self) -> str:
        delay = f" e^(-{self.theta:.3g}s)" if self.theta > 0 else ""
        return f"{self.K:.3g}{delay} / (({self.tau1:.3g}s + 1)({self.tau2:.3g}s + 1))"

    def as_dict(self) -> dict:
        return asdict(self)


def simulate(model, u, sample_time: float, u_initial: float | None = None,
             y_initial: float = 0.0) -> np.ndarray:
    """Exact sampled response of ``model`` to the held input ``u`` (see the module text).

    ``u_initial`` is the input the system was at rest at before ``u[0]`` (default ``u[0]``:
    at rest at the first input) and ``y_initial`` its output there.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or len(u) == 0:
        raise ValueError("u must be a non-empty 1-D array")
    u0 = u[0] if u_initial is None else float(u_initial)
    du = np.diff(u, prepend=u0)
    h = model.step_response(np.arange(len(u)) * float(sample_time))
    return y_initial + np.convolve(du, h)[:len(u)]


def fit_percent(y, y_model) -> float:
    """Normalised fit 100 (1 - ||y_model - y|| / ||y - mean(y)||) (%; 100 = perfect)."""
    y, y_model = np.asarray(y, dtype=float), np.asarray(y_model, dtype=float)
    spread = np.linalg.norm(y - y.mean())
    if spread == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(y_model - y) / spread))
