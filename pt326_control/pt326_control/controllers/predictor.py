"""The Smith predictor of form ``predictive``: what the sensor will read once its lag has passed,
and the plant's gain, learnt from every sample. Plain Python; no ROS.

The PT326's thermistor sees the heated air through a transport delay theta and a first-order
lag tau_s (0.1-0.2 s and 0.3 s): the heater state x runs ahead of the measured temperature y by
about (theta + tau_s) dy/dt, 0.4 s of the response, and a loop that brakes on y brakes too
late. A derivative Td dy/dt sees it but differentiates the measurement noise. The predictor
computes that lead from a model driven by the *input* instead, which has no noise, and adds it
to the measurement::

    x^[k+1]  = x^[k] + (1 - exp(-Ts/tau(u[k]))) (T_amb + g R(u[k]) - x^[k])   heater model
    s^[k+1]  = s^[k] + (1 - exp(-Ts/tau_s)) (x^[k-d] - s^[k])                 its sensor
    y_f, s_f = the measurement and s^ through the same first-order filter Tf (optional)
    y_p[k]   = y_f[k] + (x^[k] - s_f[k])                                       predicted temperature

R(u) (the map's rise over ambient) and tau come from the law; d = theta/Ts. In steady state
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

import math
from collections import deque


class _Chain:
    """Heater, delay, sensor lag, filter: one linear chain of the model."""

    def __init__(self, value: float, delay: int) -> None:
        self.heater = self.sensor = self.filtered = float(value)
        self.history: deque = deque([float(value)] * (delay + 1), maxlen=delay + 1)

    def advance(self, target: float, a: float, b: float, f: float) -> None:
        self.heater += a * (target - self.heater)
        self.history.append(self.heater)
        self.sensor += b * (self.history[0] - self.sensor)
        self.filtered += f * (self.sensor - self.filtered)


class SmithPredictor:
    """One model of heater, delay, sensor lag and measurement filter; call :meth:`advance`
    once per sample with the input held over it, then :meth:`predict` with the new sample.

    ``learn_time`` > 0: learn the gain g (within ``gain_limits``, ``gain`` the prior) at
    every :meth:`predict` while :attr:`learning`; 0: g stays ``gain``."""

    def __init__(self, sample_time: float, sensor_lag: float, delay_samples: int,
                 filter_time: float = 0.0, learn_time: float = 0.0, gain: float = 1.0,
                 gain_limits: tuple[float, float] = (0.5, 2.0)) -> None:
        self.sample_time = sample_time
        self._b = 1.0 - math.exp(-sample_time / sensor_lag) if sensor_lag > 0 else 1.0
        self._f = 1.0 - math.exp(-sample_time / filter_time) if filter_time > 0 else 1.0
        self._forget = math.exp(-sample_time / learn_time) if learn_time > 0 else None
        self._delay = int(delay_samples)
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
        self.started = True

    def advance(self, time_constant: float, ambient: float, rise: float = 0.0) -> None:
        """One sample with the input held: the heater model moves towards ``ambient`` + g
        ``rise`` (degC: the model's steady state of that input) with ``time_constant`` (s)."""
        a = 1.0 - math.exp(-self.sample_time / time_constant)
        self._free.advance(ambient, a, self._b, self._f)
        self._rise.advance(rise, a, self._b, self._f)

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

    def slope(self, time_constant: float, ambient: float, rise: float = 0.0) -> float:
        """d x^/dt (degC/s) if the input of steady state ``ambient`` + g ``rise`` were held."""
        return (ambient + self.gain * rise - self.heater) / time_constant
