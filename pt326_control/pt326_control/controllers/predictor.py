"""The Smith predictor of form ``predictive``: what the sensor will read once its lag has passed.

Plain Python; no ROS. The PT326's thermistor sees the heated air through a transport delay
theta and a first-order lag tau_s (0.1-0.2 s and 0.3 s): the heater state x runs ahead of the
measured temperature y by about (theta + tau_s) dy/dt, 0.4 s of the response, and a loop that
brakes on y brakes too late. A derivative Td dy/dt sees it but differentiates the measurement
noise. The predictor computes that lead from a model driven by the *input* instead, which has
no noise, and adds it to the measurement::

    x^[k+1]  = x^[k] + (1 - exp(-Ts/tau(u[k]))) (T_model(u[k]) - x^[k])   heater model
    s^[k+1]  = s^[k] + (1 - exp(-Ts/tau_s)) (x^[k-d] - s^[k])            its sensor (d = theta/Ts)
    y_f, s_f = the measurement and s^ through the same first-order filter Tf (optional)
    y_p[k]   = y_f[k] + (x^[k] - s_f[k])                                  predicted temperature

T_model and tau come from the law (the steady-state map and the identified time constants).
In steady state x^ = s^ = s_f, so y_p = y_f whatever the model's errors: the prediction only
adds the transient the lag hides, never an offset. The filter Tf on y reduces the measurement
noise the P path passes to the actuator; because s^ goes through the same filter, the lag the
filter adds is predicted too (it is inside the predictor's loop).
"""

from __future__ import annotations

import math
from collections import deque


class SmithPredictor:
    """One model of heater, delay, sensor lag and measurement filter; call :meth:`advance`
    once per sample with the input held over it, then :meth:`predict` with the new sample."""

    def __init__(self, sample_time: float, sensor_lag: float, delay_samples: int,
                 filter_time: float = 0.0) -> None:
        self.sample_time = sample_time
        self._b = 1.0 - math.exp(-sample_time / sensor_lag) if sensor_lag > 0 else 1.0
        self._f = 1.0 - math.exp(-sample_time / filter_time) if filter_time > 0 else 1.0
        self._delay = int(delay_samples)
        self.started = False
        self.heater = self.sensor = self.filtered_sensor = self.filtered = 0.0
        self._history: deque = deque(maxlen=self._delay + 1)

    def start(self, y: float) -> None:
        """At rest at the measured temperature ``y`` (every state equal to it)."""
        self.heater = self.sensor = self.filtered_sensor = self.filtered = float(y)
        self._history = deque([float(y)] * (self._delay + 1), maxlen=self._delay + 1)
        self.started = True

    def advance(self, target: float, time_constant: float) -> None:
        """One sample with the input held: the heater model moves towards ``target`` (degC,
        the model's steady state of that input) with ``time_constant`` (s)."""
        a = 1.0 - math.exp(-self.sample_time / time_constant)
        self.heater += a * (target - self.heater)
        self._history.append(self.heater)
        self.sensor += self._b * (self._history[0] - self.sensor)
        self.filtered_sensor += self._f * (self.sensor - self.filtered_sensor)

    def predict(self, y: float) -> float:
        """y_p for the new measurement ``y`` (starts the predictor at ``y`` if needed)."""
        if not self.started:
            self.start(y)
        self.filtered += self._f * (y - self.filtered)
        return self.filtered + self.lead

    @property
    def lead(self) -> float:
        """x^ - s_f: how far the heater model runs ahead of what the sensor shows (degC)."""
        return self.heater - self.filtered_sensor

    def slope(self, target: float, time_constant: float) -> float:
        """d x^/dt (degC/s) if the input of ``target`` were held from now."""
        return (target - self.heater) / time_constant
