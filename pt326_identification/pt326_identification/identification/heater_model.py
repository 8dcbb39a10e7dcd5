"""The heater model family for commissioning: what every PT326 staircase shows, in a dozen
parameters. Plain Python (numpy, scipy); no ROS.

Why this family. A staircase on the PT326 shows a time constant that follows the input
level and the direction of the step (simulated bench: rising 1 -> 2 V tau 14.5 s, falling
2 -> 1 V tau 6.5 s), which one linear model per region cannot hold (``identify`` warns that
"the region's steps disagree"). Both are one mechanism: the heater and air relax towards the
steady state of the input *now applied* with a time constant set by that input (more heater
power, hotter air, a slower approach: the trainer facts and the paper's eq. 2, 6.5 -> 16 s
from region I to III). A rise 1 -> 2 V relaxes with tau(2 V), the fall 2 -> 1 V with
tau(1 V): the direction is in the level. The model (the structure of ``pt326_sim.plant``,
which is our reading of the real trainer)::

    dx/dt = (T_amb + D(u(t - theta)) - x) / tau(u(t - theta))      heater and air
    dT/dt = (x - T) / tau_s                                          sensor (bead, air path)

* ``D(u)``: the steady-state rise over ambient, a monotone cubic (PCHIP) through ``rise`` at
  the ``knots`` (input volts; ``D(0) = 0``);
* ``tau(u)``: the heater's time constant, a PCHIP through ``time_constants`` at the same
  knots;
* ``tau_s`` (``sensor_lag``) and ``theta`` (``transport_delay``);
* the heater gets no more than ``input_max`` (the trainer's 13 V input behind the x3.25
  interface: 4.0 DAQ V).

With knots at the levels an experiment holds, that is ``1 + 2 K + 2`` parameters for K
levels above 0 (K = 4: 11, with the ambient 12). The response to a held input is solved in
closed form (two cascaded lags), so a record costs one ``exp`` per sample and segment of
constant input, vectorised over the segment.

Timing convention (the driver's): ``u[k]`` is held over ``[t_k, t_k+1)``, ``y[k]`` is read
at ``t_k`` (so ``y[k]`` depends on ``u[..k-1]``); the record starts at rest at the
steady state of ``u_initial`` (default 0 V: at ambient).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import PchipInterpolator


@dataclass(frozen=True)
class HeaterModel:
    ambient: float  # degC at 0 V, at rest
    knots: tuple[float, ...]  # input V, increasing, the first 0
    rise: tuple[float, ...]  # steady-state rise over ambient at the knots (degC), rise[0] = 0
    time_constants: tuple[float, ...]  # heater time constant at the knots (s)
    sensor_lag: float  # s
    transport_delay: float  # s
    input_max: float = 4.0  # V: the heater gets no more
    _rise_fn: object = field(init=False, repr=False, compare=False)
    _tau_fn: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("knots", "rise", "time_constants"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        k = self.knots
        if len(k) < 2 or len(self.rise) != len(k) or len(self.time_constants) != len(k):
            raise ValueError("a heater model needs at least 2 knots and one rise and one "
                             "time constant per knot")
        if any(b <= a for a, b in zip(k, k[1:])) or k[0] != 0.0:
            raise ValueError(f"the knots must start at 0 V and increase, got {list(k)}")
        numbers = [self.ambient, *self.rise, *self.time_constants, self.sensor_lag,
                   self.transport_delay, self.input_max]
        if not all(math.isfinite(v) for v in numbers):
            raise ValueError("the heater model's parameters must be finite")
        if min(self.time_constants) <= 0 or self.sensor_lag <= 0:
            raise ValueError("time constants must be positive")
        if self.transport_delay < 0:
            raise ValueError("the transport delay must not be negative")
        object.__setattr__(self, "_rise_fn", PchipInterpolator(k, self.rise, extrapolate=True))
        object.__setattr__(self, "_tau_fn",
                           PchipInterpolator(k, self.time_constants, extrapolate=True))

    # ---- the static and dynamic maps -------------------------------------------------------
    def effective_input(self, u):
        return np.clip(u, 0.0, self.input_max)

    def steady_rise(self, u):
        """D(u), degC over ambient (the input limited to 0..input_max)."""
        return self._rise_fn(self.effective_input(u))

    def steady_state(self, u):
        """The temperature the sensor settles at for a held input (degC)."""
        return self.ambient + self.steady_rise(u)

    def time_constant(self, u):
        return np.maximum(self._tau_fn(self.effective_input(u)), 1e-6)

    # ---- the response -----------------------------------------------------------------------
    def simulate(self, u, sample_time: float, u_initial: float = 0.0,
                 state: tuple[float, float] | None = None) -> np.ndarray:
        """y[k] at t_k = k Ts for the inputs u[k] held over [t_k, t_k+1), from rest at
        ``u_initial``'s steady state (or from ``state`` = (heater, sensor) degC)."""
        u = np.asarray(u, dtype=float)
        n, ts = len(u), float(sample_time)
        if n == 0:
            return np.zeros(0)
        # the input the heater sees: u[k] over [k Ts + theta, (k+1) Ts + theta)
        prev = np.r_[u_initial, u[:-1]]
        changes = np.flatnonzero(u != prev)
        times = changes * ts + self.transport_delay
        values = u[changes]
        t = np.arange(n) * ts
        y = np.empty(n)
        x0 = self.steady_state(u_initial) if state is None else state[0]
        s0 = x0 if state is None else state[1]
        v_now, t_now = u_initial, -math.inf
        edges = np.r_[times, math.inf]
        lo = 0
        for j in range(len(edges)):
            end = edges[j]
            hi = int(np.searchsorted(t, end, side="left"))  # samples with t_k < end
            if hi > lo:
                dt = t[lo:hi] - t_now
                y[lo:hi] = self._sensor(v_now, x0, s0, dt)
            if j == len(times):
                break
            x0, s0 = self._advance(v_now, x0, s0, end - t_now) if t_now > -math.inf else \
                (x0, s0)
            v_now, t_now, lo = values[j], end, hi
        return y

    def _sensor(self, v, x0, s0, dt):
        target = float(self.steady_state(v))
        if not np.all(np.isfinite(dt)):  # before any change: at rest
            return np.full(np.shape(dt), s0)
        tau, ts = float(self.time_constant(v)), self.sensor_lag
        a = x0 - target
        if abs(tau - ts) < 1e-9 * tau:
            return target + (s0 - target + a * dt / tau) * np.exp(-dt / ts)
        c = a * tau / (tau - ts)
        return target + c * np.exp(-dt / tau) + (s0 - target - c) * np.exp(-dt / ts)

    def _advance(self, v, x0, s0, dt):
        target = float(self.steady_state(v))
        x = target + (x0 - target) * math.exp(-dt / float(self.time_constant(v)))
        return x, float(self._sensor(v, x0, s0, np.array([dt]))[0])

    # ---- as a parameter vector (the fit's) --------------------------------------------------
    @property
    def parameter_names(self) -> list[str]:
        return (["ambient"] + [f"rise@{u:g}V" for u in self.knots[1:]]
                + [f"tau@{u:g}V" for u in self.knots] + ["sensor_lag", "transport_delay"])

    def vector(self) -> np.ndarray:
        return np.array([self.ambient, *self.rise[1:], *self.time_constants, self.sensor_lag,
                         self.transport_delay])

    def with_vector(self, p) -> HeaterModel:
        k = len(self.knots)
        p = [float(v) for v in p]
        return HeaterModel(p[0], self.knots, (0.0, *p[1:k]), tuple(p[k:2 * k]), p[2 * k],
                           p[2 * k + 1], self.input_max)

    def scaled(self, rise: float = 1.0, time_constants: float = 1.0) -> HeaterModel:
        """The same shape with the rise and the time constants scaled (a conservative
        prediction, a prior)."""
        return HeaterModel(self.ambient, self.knots, tuple(r * rise for r in self.rise),
                           tuple(t * time_constants for t in self.time_constants),
                           self.sensor_lag, self.transport_delay, self.input_max)


def model_of_plant(params, knots=(0.0, 1.0, 2.0, 3.0, 4.0)) -> HeaterModel:
    """The heater model of a simulated unit (``pt326_sim.plant.PlantParams``), read at
    ``knots``: its true values, to judge an identification against and to predict with."""
    from pt326_sim.plant import PT326Plant
    plant = PT326Plant(params, seed=None)
    return HeaterModel(params.ambient_temperature, tuple(knots),
                       tuple(plant.steady_state_rise(u) for u in knots),
                       tuple(plant.time_constant(u) for u in knots), params.sensor_lag,
                       params.transport_delay, params.input_max)
