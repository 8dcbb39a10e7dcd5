"""The identified regional models as a plant, and a closed-loop step check on it. No ROS.

:class:`IdentifiedPlant` is what `identify` found, run forward in time as a plant: one model
per input region (one structure for all), switched on the input as the identification did
(a change of the input belongs to the region of its mid-level: that region's gain moves the
steady state, its time constants govern the relaxation from then on, after its dead time) with
the state carried across switches (:mod:`switched_response`, one step at a time). It has the
simulated bench's interface (``set_input(volts)``, ``step(dt)``, ``measure()``,
``temperature``), so `tune` checks its gains on it when the recording is not of a PT326:
nonlinear region switching over the identified regions, with actuator saturation, and no
simulated PT326 in sight.

The steady state: at rest at ``(u_rest, y_rest)``, and elsewhere the piecewise-linear map
whose slope in each region is that region's gain.

:func:`model_step_check` is the loop (the switching controller core on this plant, one
setpoint step from rest); the shared closed-loop simulation will take it over.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from pt326_control.controllers import controller_class
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_identification.tuning.loop_checks import DESIGN_FORM, BenchStep, step_check_metrics


@dataclass(frozen=True)
class RegionalModels:
    """Models by region (region i: ``bounds[i-1] <= u < bounds[i]``) and a rest point."""

    models: tuple  # process_models models, one structure
    bounds: tuple[float, ...]
    u_rest: float
    y_rest: float

    def region(self, u: float) -> int:
        return bisect.bisect_right(list(self.bounds), u)

    def steady_output(self, u: float) -> float:
        """The piecewise-linear steady-state map through the rest point."""
        edges = [-np.inf, *self.bounds, np.inf]
        lo, hi, sign = (self.u_rest, u, 1.0) if u >= self.u_rest else (u, self.u_rest, -1.0)
        total = 0.0
        for i, m in enumerate(self.models):
            a, b = max(lo, edges[i]), min(hi, edges[i + 1])
            if b > a:
                total += float(m.gain) * (b - a)
        return self.y_rest + sign * total

    def steady_input(self, y: float, u_min: float, u_max: float) -> float:
        """The held input in ``[u_min, u_max]`` at which the models settle at ``y``."""
        f_lo, f_hi = self.steady_output(u_min) - y, self.steady_output(u_max) - y
        if f_lo * f_hi > 0:
            raise ValueError(f"{y:.4g} is outside what the identified models can hold with "
                             f"inputs {u_min:g}..{u_max:g} ({self.steady_output(u_min):.4g}.."
                             f"{self.steady_output(u_max):.4g})")
        return brentq(lambda u: self.steady_output(u) - y, u_min, u_max, xtol=1e-9)


class IdentifiedPlant:
    """The regional models as a plant (see the module)."""

    def __init__(self, regional: RegionalModels, u_rest: float | None = None,
                 noise_std: float = 0.0, seed: int | None = 0) -> None:
        self.regional = regional
        u0 = regional.u_rest if u_rest is None else float(u_rest)
        y0 = regional.steady_output(u0)
        self._active = regional.models[regional.region(u0)]
        self._x = self._active.rest_state(y0)
        self._x_ss = self._x.copy()
        self._u = u0
        self._time = 0.0
        self._pending: list[tuple[float, float, int]] = []  # (activation time, du, region)
        self._noise = float(noise_std)
        self._rng = np.random.default_rng(seed)

    def set_input(self, volts: float) -> None:
        """Hold ``volts`` from now on (a change is a step of the region of its mid-level)."""
        u = float(volts)
        if u != self._u:
            r = self.regional.region((u + self._u) / 2)
            theta = self.regional.models[r].theta
            self._pending.append((self._time + theta, u - self._u, r))
            self._pending.sort(key=lambda p: p[0])
            self._u = u

    @property
    def command(self) -> float:
        return self._u

    def _relax(self, dt: float) -> None:
        if dt > 0:
            self._x = self._x_ss + self._active.relax(self._x - self._x_ss, dt)[:, 0]

    def step(self, dt: float) -> None:
        """Advance by ``dt`` seconds, the steps whose dead time ends on the way taking effect."""
        end = self._time + float(dt)
        while self._pending and self._pending[0][0] <= end:
            t_act, du, r = self._pending.pop(0)
            self._relax(t_act - self._time)
            self._time = t_act
            model = self.regional.models[r]
            self._x_ss = self._x_ss + model.steady_gains() * du
            self._active = model
        self._relax(end - self._time)
        self._time = end

    @property
    def time(self) -> float:
        return self._time

    @property
    def temperature(self) -> float:
        """The output (in the recording's output unit; a temperature for a heater)."""
        return float(self._active.output(self._x[:, None])[0])

    def measure(self) -> float:
        """The measured output: the output plus white noise of ``noise_std``."""
        noise = self._rng.normal(0.0, self._noise) if self._noise > 0 else 0.0
        return self.temperature + noise


def model_step_check(config: SwitchingPIConfig, y_from: float, y_to: float,
                     regional: RegionalModels, duration_s: float = 40.0,
                     form: str = DESIGN_FORM) -> BenchStep:
    """The switching controller on the :class:`IdentifiedPlant`, setpoint ``y_from`` ->
    ``y_to``, from rest at ``y_from`` (the input that holds it, the integrator there)."""
    u0 = regional.steady_input(y_from, config.output_min, config.output_max)
    regional.steady_input(y_to, config.output_min, config.output_max)  # reachable?
    plant = IdentifiedPlant(regional, u_rest=u0)
    law = controller_class(form)
    controller = law(config)
    controller.reset(output=u0)
    ts = config.sample_time
    # two samples at y_from and the law's settle time, then the step (as the bench check)
    n_hold = 2 + int(round(law.settle_time / ts))
    n = n_hold + int(round(duration_s / ts)) + 1
    t = np.arange(n) * ts
    r = np.where(np.arange(n) < n_hold, y_from, y_to)
    y, u = np.empty(n), np.empty(n)
    for k in range(n):
        y[k] = plant.measure()
        u[k] = controller.update(r[k], y[k]).output
        plant.set_input(u[k])
        plant.step(ts)
    return BenchStep(step_check_metrics(t, y, r, u, config, n_hold, y_from, y_to), t, y, r, u)
