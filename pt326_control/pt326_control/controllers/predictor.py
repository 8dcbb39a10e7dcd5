"""The Smith predictor of form ``predictive``: what the sensor will read once its lag has passed,
and the plant's gain, learnt from every sample. Plain Python; no ROS.

The PT326's thermistor sees the heated air through a transport delay theta and a first-order
lag tau_s (0.1-0.2 s and 0.3 s): the heater state x runs ahead of the measured temperature y by
about (theta + tau_s) dy/dt, 0.4 s of the response, and a loop that brakes on y brakes too
late. A derivative Td dy/dt sees it but differentiates the measurement noise. The predictor
computes that lead from a model driven by the *input* instead, which has no noise, and adds it
to the measurement::

    x^[k+1]  = x^[k] + (1 - exp(-Ts/tau(u[k]))) (T_amb + g R(u[k]) - x^[k])   heater model
    s^[k+1]  = s^[k] e + (1 - e) x^(t - theta), exactly over the sample (e = exp(-Ts/tau_s),
               x^(t - theta) the straight line through the delayed sample values)     its sensor
    y_f, s_f = the measurement and s^ through the same first-order filter Tf (optional)
    y_p[k]   = y_f[k] + (x^[k] - s_f[k])                                       predicted temperature

R(u) (the map's rise over ambient) and tau come from the law; theta need not be whole
samples. In steady state
x^ = s^ = s_f, so y_p = y_f whatever the model's errors: the prediction only adds the transient
the lag hides, never an offset.

**The gain g, learnt online.** The chain is linear in its states and the schedule tau(u)
depends on the input only, so the model is the sum of two chains driven by the same input:
one from the initial temperature towards T_amb (the *free* response, x0, s0_f) and one from
zero towards R(u) (the *rise*, x1, s1_f), and x^ = x0 + g x1 for any constant g: the model's
filtered sensor s_f = s0_f + g s1_f is linear in g. The least-squares g over the recent
samples, each weighted by exp(-age/T_learn), and a prior g_0 worth one sample of one degree,

    g[k] = (sum w (y_f - s0_f) s1_f + g_0) / (sum w s1_f^2 + 1)      within the gain limits,

is two running sums (an exact recursive least squares, the model being linear in g): the gain
for which the model, driven by the inputs that were really applied, best explains what the
sensor read. It needs no steady state: a few seconds after the loop arrives at a setpoint g is
the plant's gain at the input that holds it. The law pauses the learning while it runs at
the actuator limit (:attr:`learning`): a bang's slope is the gain over the time constant's
scale, which the map cannot tell apart (a throttle changes both alike), and the hold needs
the gain alone.
"""

from __future__ import annotations

import copy
import math
from collections import deque

#: the time (s) over which the model's error (measurement less model) is averaged for a rollout
ERROR_TIME = 1.0


class _Chain:
    """Heater, delay, sensor lag, filter: one linear chain of the model.

    The delay need not be whole samples and the sensor is not driven by a held value: the
    heater is known at the sample instants, so the delayed heater x(t - theta) over a sample is
    the straight line between its values interpolated at t_k - theta and t_k+1 - theta, and
    the sensor lag's exact response to that ramp is used. (Holding the delayed sample over
    the interval instead makes the model's delay half a sample shorter than theta.)"""

    def __init__(self, value: float, delay: float) -> None:
        self.heater = self.sensor = self.filtered = float(value)
        self._delay = float(delay)
        n = int(math.floor(self._delay)) + 3
        self.history: deque = deque([float(value)] * n, maxlen=n)

    def delayed(self, lag: float) -> float:
        """The heater ``lag`` samples before the newest one, linearly interpolated."""
        n = int(math.floor(lag))
        f = lag - n
        h = self.history
        return h[-1 - n] * (1.0 - f) + h[-2 - n] * f

    def advance(self, target: float, a: float, e: float, ramp: float, f: float) -> None:
        """``a``: the heater's step factor; ``e`` = exp(-Ts/tau_s) and ``ramp`` = tau_s/Ts
        (1 - e): the sensor lag's response to a ramp over the sample; ``f``: the filter's."""
        self.heater += a * (target - self.heater)
        self.history.append(self.heater)
        v0, v1 = self.delayed(self._delay + 1.0), self.delayed(self._delay)
        self.sensor = v1 + (self.sensor - v0) * e - (v1 - v0) * ramp
        self.filtered += f * (self.sensor - self.filtered)


class SmithPredictor:
    """One model of heater, delay, sensor lag and measurement filter; call :meth:`advance`
    once per sample with the input held over it, then :meth:`predict` with the new sample.

    ``learn_time`` > 0: learn the gain g (within ``gain_limits``, ``gain`` the prior) at
    every :meth:`predict` while :attr:`learning`; 0: g stays ``gain``."""

    def __init__(self, sample_time: float, sensor_lag: float, delay_samples: float,
                 filter_time: float = 0.0, learn_time: float = 0.0, gain: float = 1.0,
                 gain_limits: tuple[float, float] = (0.5, 2.0)) -> None:
        self.sample_time = sample_time
        self._e = math.exp(-sample_time / sensor_lag) if sensor_lag > 0 else 0.0
        self._ramp = sensor_lag / sample_time * (1.0 - self._e)
        self._f = 1.0 - math.exp(-sample_time / filter_time) if filter_time > 0 else 1.0
        self._forget = math.exp(-sample_time / learn_time) if learn_time > 0 else None
        self._error_step = 1.0 - math.exp(-sample_time / ERROR_TIME)
        self._delay = float(delay_samples)
        self._limits = gain_limits
        self.prior = self.gain = float(gain)
        self.learning = True
        self.start(0.0)
        self.started = False

    def start(self, y: float) -> None:
        """At rest at the measured temperature ``y`` (every state equal to it)."""
        self._free, self._rise = _Chain(y, self._delay), _Chain(0.0, self._delay)
        self.filtered = float(y)
        self._sxx = self._sxy = 0.0
        self.error = 0.0  # y_f - s_f averaged over ERROR_TIME: the model's present error
        self.started = True

    def advance(self, time_constant: float, ambient: float, rise: float = 0.0) -> None:
        """One sample with the input held: the heater model moves towards ``ambient`` + g
        ``rise`` (degC: the model's steady state of that input) with ``time_constant`` (s)."""
        a = 1.0 - math.exp(-self.sample_time / time_constant)
        self._free.advance(ambient, a, self._e, self._ramp, self._f)
        self._rise.advance(rise, a, self._e, self._ramp, self._f)

    def predict(self, y: float) -> float:
        """y_p for the new measurement ``y`` (starts the predictor at ``y`` if needed); learns
        the gain from it first."""
        if not self.started:
            self.start(y)
        self.filtered += self._f * (y - self.filtered)
        if self._forget is not None and self.learning:
            phi = self._rise.filtered
            self._sxx = self._forget * self._sxx + phi * phi
            self._sxy = self._forget * self._sxy + phi * (self.filtered - self._free.filtered)
            g = (self._sxy + self.prior) / (self._sxx + 1.0)
            self.gain = min(max(g, self._limits[0]), self._limits[1])
        self.error += self._error_step * (self.filtered - self.filtered_sensor - self.error)
        return self.filtered + self.lead

    @property
    def heater(self) -> float:
        """x^ = x0 + g x1 (degC)."""
        return self._free.heater + self.gain * self._rise.heater

    @property
    def sensor(self) -> float:
        """s^ = s0 + g s1: what the model's sensor reads (degC)."""
        return self._free.sensor + self.gain * self._rise.sensor

    @property
    def filtered_sensor(self) -> float:
        """s_f = s0_f + g s1_f: the model's reading of the sensor, filtered (degC)."""
        return self._free.filtered + self.gain * self._rise.filtered

    @property
    def lead(self) -> float:
        """x^ - s_f: how far the heater model runs ahead of what the sensor shows (degC)."""
        return self.heater - self.filtered_sensor

    def rollout(self, segments, ambient: float, horizon: int) -> list[float]:
        """What the model's sensor would read at the next ``horizon`` samples (degC, as the
        measurement: the model's present error added), with the inputs of ``segments``: (n
        samples, time constant s, rise degC) in turn, the last one held to the horizon; the
        model's error is :attr:`error` (averaged: one sample's is mostly noise). A copy of the
        chain, combined (x0 + g x1: it is linear); the model is left as it is."""
        g, f, r = self.gain, self._free, self._rise
        heater = f.heater + g * r.heater
        sensor = f.sensor + g * r.sensor
        history = [a + g * b for a, b in zip(f.history, r.history)]
        offset = self.error
        e, ramp, d = self._e, self._ramp, self._delay
        n0 = int(math.floor(d))
        frac = d - n0
        out = []
        plan = [(n, 1.0 - math.exp(-self.sample_time / tau), ambient + g * rise)
                for n, tau, rise in segments]
        i, left = 0, plan[0][0]
        for _ in range(horizon):
            while left <= 0 and i < len(plan) - 1:
                i += 1
                left = plan[i][0]
            _, a, target = plan[i]
            left -= 1
            heater += a * (target - heater)
            history.append(heater)
            v1 = history[-1 - n0] * (1.0 - frac) + history[-2 - n0] * frac
            v0 = history[-2 - n0] * (1.0 - frac) + history[-3 - n0] * frac
            sensor = v1 + (sensor - v0) * e - (v1 - v0) * ramp
            out.append(sensor + offset)
        return out

    def slope(self, time_constant: float, ambient: float, rise: float = 0.0) -> float:
        """d x^/dt (degC/s) if the input of steady state ``ambient`` + g ``rise`` were held."""
        return (ambient + self.gain * rise - self.heater) / time_constant


class FallBank:
    """The fall's time constant, learnt while the heater is off.

    At 0 V the heater falls towards the ambient, which is known (measured at rest before the
    first setpoint), so the measured decay tells its time constant apart from the gain (which
    only scales the distance left to fall, already known from the hold before). The model is
    not linear in the time constant: a bank of copies of the predictor, one per scale s of
    tau(0) on a grid, each run with s tau(0) from the fall's start, and each scale's cost

        J(s) = sum (y_f - s_f(s))^2 + (s - s_0)^2      (the prior s_0 worth one sample of 1 degC)

    the least squares of the model against the measurement over the fall. The best scale (J's
    minimum, refined by a parabola through its neighbours) and the prediction interpolated
    between the two members that bracket it; :meth:`nearest` continues as the model."""

    def __init__(self, predictor: SmithPredictor, prior: float,
                 limits: tuple[float, float], step: float = 0.025) -> None:
        n = int(round((limits[1] - limits[0]) / step)) + 1
        self.scales = [limits[0] + i * step for i in range(n)]
        self.step = step
        self.members = [copy.deepcopy(predictor) for _ in self.scales]
        for m in self.members:
            m.learning = False  # a bang: the gain is not what it shows
        self.cost = [(sc - prior) ** 2 for sc in self.scales]
        self.predictions = [predictor.filtered + predictor.lead] * n

    def advance(self, time_constant: float, ambient: float, rise: float) -> None:
        """One sample at the bank's input: each member with its scale of ``time_constant``."""
        for sc, m in zip(self.scales, self.members):
            m.advance(sc * time_constant, ambient, rise)

    def predict(self, y: float) -> float:
        """Every member's y_p for ``y``, each one's cost updated; the best one's y_p."""
        for i, m in enumerate(self.members):
            self.predictions[i] = m.predict(y)
            self.cost[i] += (m.filtered - m.filtered_sensor) ** 2
        i, frac = self._best()
        j = min(i + 1, len(self.members) - 1)
        return self.predictions[i] * (1.0 - frac) + self.predictions[j] * frac

    def _best(self) -> tuple[int, float]:
        """(index, fraction towards the next member) of the cost's minimum."""
        J, n = self.cost, len(self.cost)
        k = min(range(n), key=J.__getitem__)
        offset = 0.0
        if 0 < k < n - 1:
            curve = J[k - 1] - 2.0 * J[k] + J[k + 1]
            if curve > 0:
                offset = 0.5 * (J[k - 1] - J[k + 1]) / curve
        if offset < 0:
            return k - 1, 1.0 + offset
        return k, offset

    @property
    def scale(self) -> float:
        """The best scale of tau(0) so far."""
        i, frac = self._best()
        return self.scales[i] + frac * self.step

    @property
    def nearest(self) -> SmithPredictor:
        """The member closest to the best scale (learning again)."""
        i, frac = self._best()
        m = self.members[min(i + (1 if frac > 0.5 else 0), len(self.members) - 1)]
        return m
