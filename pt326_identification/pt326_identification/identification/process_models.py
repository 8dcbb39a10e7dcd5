"""Low-order process models and their exact sampled responses. No ROS.

Four structures, as identification texts name them::

    first order (FO)                     G(s) = K / (tau s + 1)
    first order plus dead time (FOPDT)   G(s) = K e^(-theta s) / (tau s + 1)
    second order plus dead time (SOPDT)  G(s) = K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1))
    two lags in parallel                 G(s) = e^(-theta s) (K_fast / (tau_fast s + 1)
                                                            + K_slow / (tau_slow s + 1))

The last is a fast mode plus a slow creep with a common dead time (an air heater whose tube
walls warm up slowly); its gain is ``K_fast + K_slow``.

Each model has a physical state-space form (:meth:`state_space`: the states are outputs of
lags, in output units) used for two things: the exact discrete recursion
(:mod:`zoh_discretisation`, run by ``scipy.signal.lfilter``) and the closed-form relaxation of
the state between input steps (:meth:`relax`), with which regional models carry their state
across region switches (:mod:`switched_response`).

Sampling convention (the driver's): ``u[k]`` is held over ``[t_k, t_k + Ts)`` (zero-order
hold) and ``y[k]`` is measured at ``t_k``, so ``y[k]`` depends on ``u[0..k-1]`` only.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np

from pt326_identification.identification.zoh import delayed_response, zoh_filter

#: A dead time below this fraction of a sample cannot be told from none: it is taken as 0.
NEGLIGIBLE_DEAD_TIME = 0.01


def _check(values, taus: dict, theta) -> None:
    """Finite parameters, time constants > 0, a dead time >= 0; else ValueError naming them."""
    if not all(math.isfinite(v) for v in values):
        raise ValueError("model parameters must be finite")
    if any(t <= 0 for t in taus.values()) or theta < 0:
        got = ", ".join(f"{k}={v!r}" for k, v in {**taus, "theta": theta}.items())
        raise ValueError(f"need {', '.join(taus)} > 0 and theta >= 0, got {got}")


def _delay_text(theta: float) -> str:
    return f" e^(-{theta:.3g}s)" if theta > 0 else ""


def _pairwise_relax(t1: float, t2: float, dt: np.ndarray) -> np.ndarray:
    """Weight of a first lag's deviation (tau1) in the second lag (tau2) after dt: the
    response of x2' = (x1 - x2)/tau2 to x1 = e^(-t/tau1)."""
    if abs(t1 - t2) <= 1e-6 * max(t1, t2):
        return (dt / t2) * np.exp(-dt / t2)
    return t1 / (t1 - t2) * (np.exp(-dt / t1) - np.exp(-dt / t2))


class _Model:
    """What all structures share: exact responses from their state-space form."""

    theta: float

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    @property
    def gain(self) -> float:
        a, b, c = self.state_space()
        return float(-c @ np.linalg.solve(a, b))

    def step_response(self, t) -> np.ndarray:
        """Response to a unit step at t = 0 (from rest), at times ``t`` (s)."""
        s = np.maximum(np.asarray(t, dtype=float) - self.theta, 0.0)
        gains = self.steady_gains()
        dev = self.relax(-gains, s)
        return self.output(gains[:, None] + dev)

    def steady_gains(self) -> np.ndarray:
        """The steady state per unit of held input (a vector: one entry per state)."""
        a, b, _ = self.state_space()
        return -np.linalg.solve(a, b)

    def output(self, x: np.ndarray) -> np.ndarray:
        return self.state_space()[2] @ x

    def discrete(self, sample_time: float) -> control.TransferFunction:
        """Exact ZOH discretisation including the dead time (:mod:`zoh_discretisation`)."""
        a, b, c = self.state_space()
        f = zoh_filter(a, b, c, self.theta, sample_time)
        num = np.trim_zeros(np.r_[np.zeros(f.delay_samples), f.b], "b")
        den = np.r_[f.a, np.zeros(len(num) - len(f.a))] if len(num) > len(f.a) else f.a
        num = np.r_[num, np.zeros(len(den) - len(num))]
        return control.tf(np.trim_zeros(num, "f") if np.any(num) else [0.0], den,
                          float(sample_time))

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class FirstOrderModel(_Model):
    """K e^(-theta s) / (tau s + 1); ``theta = 0`` is the paper's first-order model (eq. 2)."""

    K: float
    tau: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        _check((self.K, self.tau, self.theta), {"tau": self.tau}, self.theta)

    def state_space(self):
        return np.array([[-1.0 / self.tau]]), np.array([self.K / self.tau]), np.array([1.0])

    def relax(self, dev, dt) -> np.ndarray:
        """State deviations from the steady state ``dt`` after they were ``dev``."""
        return np.asarray(dev, float)[:, None] * np.exp(-np.atleast_1d(dt) / self.tau)

    def rest_state(self, y: float) -> np.ndarray:
        return np.array([float(y)])

    def steady_gains(self) -> np.ndarray:
        return np.array([self.K])

    def output(self, x: np.ndarray) -> np.ndarray:
        return x[0]

    @property
    def slowest_time_constant(self) -> float:
        return self.tau

    def describe(self) -> str:
        return f"{self.K:.3g}{_delay_text(self.theta)} / ({self.tau:.3g}s + 1)"


@dataclass(frozen=True)
class SecondOrderModel(_Model):
    """K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1)), tau1 >= tau2 (overdamped), as two lags in
    series (states: the first lag's output, then the output)."""

    K: float
    tau1: float
    tau2: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        _check((self.K, self.tau1, self.tau2, self.theta), {"tau1": self.tau1, "tau2": self.tau2},
               self.theta)
        if self.tau2 > self.tau1:  # one model, one name: the slower lag is tau1
            t1, t2 = self.tau2, self.tau1
            object.__setattr__(self, "tau1", t1)
            object.__setattr__(self, "tau2", t2)

    def state_space(self):
        a = np.array([[-1.0 / self.tau1, 0.0], [1.0 / self.tau2, -1.0 / self.tau2]])
        return a, np.array([self.K / self.tau1, 0.0]), np.array([0.0, 1.0])

    def relax(self, dev, dt) -> np.ndarray:
        dt = np.atleast_1d(np.asarray(dt, float))
        d1, d2 = float(dev[0]), float(dev[1])
        x1 = d1 * np.exp(-dt / self.tau1)
        x2 = d2 * np.exp(-dt / self.tau2) + d1 * _pairwise_relax(self.tau1, self.tau2, dt)
        return np.vstack([x1, x2])

    def rest_state(self, y: float) -> np.ndarray:
        return np.array([float(y), float(y)])

    def steady_gains(self) -> np.ndarray:
        return np.array([self.K, self.K])

    def output(self, x: np.ndarray) -> np.ndarray:
        return x[1]

    @property
    def tau(self) -> float:
        """The sum of the lags (the mean residence time), for a first-order summary."""
        return self.tau1 + self.tau2

    @property
    def slowest_time_constant(self) -> float:
        return self.tau1

    def transfer_function(self) -> control.TransferFunction:
        return control.tf([self.K], np.polymul([self.tau1, 1.0], [self.tau2, 1.0]))

    def describe(self) -> str:
        return (f"{self.K:.3g}{_delay_text(self.theta)} / (({self.tau1:.3g}s + 1)"
                f"({self.tau2:.3g}s + 1))")


@dataclass(frozen=True)
class TwoLagModel(_Model):
    """e^(-theta s) (K_fast/(tau_fast s + 1) + K_slow/(tau_slow s + 1)), tau_fast <= tau_slow:
    two lags in parallel with a common dead time (states: each lag's output)."""

    K_fast: float
    tau_fast: float
    K_slow: float
    tau_slow: float
    theta: float = 0.0

    def __post_init__(self) -> None:
        _check((self.K_fast, self.tau_fast, self.K_slow, self.tau_slow, self.theta),
               {"tau_fast": self.tau_fast, "tau_slow": self.tau_slow}, self.theta)
        if self.tau_fast > self.tau_slow:  # the fast lag is the fast one
            kf, tf, ks, ts = self.K_slow, self.tau_slow, self.K_fast, self.tau_fast
            for name, v in (("K_fast", kf), ("tau_fast", tf), ("K_slow", ks), ("tau_slow", ts)):
                object.__setattr__(self, name, v)

    def state_space(self):
        a = np.diag([-1.0 / self.tau_fast, -1.0 / self.tau_slow])
        return a, np.array([self.K_fast / self.tau_fast, self.K_slow / self.tau_slow]), \
            np.array([1.0, 1.0])

    def relax(self, dev, dt) -> np.ndarray:
        dt = np.atleast_1d(np.asarray(dt, float))
        return np.vstack([dev[0] * np.exp(-dt / self.tau_fast),
                          dev[1] * np.exp(-dt / self.tau_slow)])

    def rest_state(self, y: float) -> np.ndarray:
        return np.array([float(y), 0.0])

    def steady_gains(self) -> np.ndarray:
        return np.array([self.K_fast, self.K_slow])

    def output(self, x: np.ndarray) -> np.ndarray:
        return x[0] + x[1]

    @property
    def K(self) -> float:
        return self.K_fast + self.K_slow

    @property
    def slowest_time_constant(self) -> float:
        return self.tau_slow

    def describe(self) -> str:
        return (f"e^(-{self.theta:.3g}s) " if self.theta > 0 else "") + (
            f"({self.K_fast:.3g} / ({self.tau_fast:.3g}s + 1) + {self.K_slow:.3g} / "
            f"({self.tau_slow:.3g}s + 1))")


def simulate(model, u, sample_time: float, u_initial: float | None = None,
             y_initial: float = 0.0) -> np.ndarray:
    """Exact sampled response of ``model`` to the held input ``u``: the ZOH recursion of
    :mod:`zoh_discretisation` by ``lfilter`` (linear cost).

    ``u_initial`` is the input the system was at rest at before ``u[0]`` (default ``u[0]``:
    at rest at the first input) and ``y_initial`` its output there.
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or len(u) == 0:
        raise ValueError("u must be a non-empty 1-D array")
    u0 = u[0] if u_initial is None else float(u_initial)
    a, b, c = model.state_space()
    return y_initial + delayed_response(zoh_filter(a, b, c, model.theta, sample_time), u - u0)


def fit_percent(y, y_model) -> float:
    """Normalised fit 100 (1 - ||y_model - y|| / ||y - mean(y)||) (%; 100 = perfect)."""
    y, y_model = np.asarray(y, dtype=float), np.asarray(y_model, dtype=float)
    spread = np.linalg.norm(y - y.mean())
    if spread == 0:
        return math.nan
    return float(100.0 * (1.0 - np.linalg.norm(y_model - y) / spread))
