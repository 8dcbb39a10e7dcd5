"""Form ``predictive``'s config and parameters: the switching PI's, plus the plant model the
predictor and the predictive brake use (``predictive_pi.py``). Plain Python; no ROS.

The model is the paper's own identification, written in the map the feedforward already has:

* steady state: the feedforward map read backwards, u -> T_map(u) (piecewise linear through
  ``feedforward_inputs`` / ``feedforward_temperatures``, extrapolated), as a rise over the
  map's first (0 V) temperature, scaled by the learnt gain g and added to the ambient:
  T_model(u) = T_amb + g (T_map(u) - T_map(0));
* time constant: ``model_time_constants`` at the same inputs (eq. 2's 6.5, 15, 16 s at 1, 2,
  3 V; the value at 0 V is the fall back to ambient), interpolated in u;
* sensor: ``sensor_lag`` tau_s and ``transport_delay`` theta (any fraction of a sample);
* the heater gets no more than ``heater_input_max`` (4.0 V: the trainer saturates at 13 V
  behind the x3.25 interface), whatever the DAQ writes above it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pt326_control.controllers.switching_pi import PARAMETERS as SWITCHING_PARAMETERS
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_sim.facts import EQ2_MODELS, STAIRCASE_INPUTS, STAIRCASE_TEMPERATURES
from pt326_sim.parameter_schema import Param, Schema

#: The heater's time constant at 0, 1, 2, 3 V (s): eq. (2)'s at 1, 2, 3 V; at 0 V the fall to
#: ambient (faster: 4.8 s on the simulated bench; the paper identifies no 0 V step).
MODEL_TIME_CONSTANTS = (5.0, *(tau for _, tau in EQ2_MODELS))

PREDICTIVE_PARAMETERS = Schema((
    Param("model_time_constants", list(MODEL_TIME_CONSTANTS), "Heater time constant (s) at "
          "each feedforward input, for the predictor and the brake (form predictive)",
          bounds=(0.01, None)),
    Param("heater_input_max", 4.0, "The input (V) above which the heater gets no more: the "
          "trainer's 13 V input limit through the x3.25 interface (form predictive's model)",
          bounds=(0.01, None)),
    Param("sensor_lag", 0.3, "Sensor lag tau_s (s) the predictor compensates (form "
          "predictive)", bounds=(0.0, 10.0)),
    Param("transport_delay", 0.15, "Heater-to-sensor delay (s; any fraction of a sample) "
          "the predictor compensates (form predictive)", bounds=(0.0, 5.0)),
    Param("measurement_filter", 0.1, "Tf (s): first-order filter of the measurement, "
          "compensated by the predictor (form predictive; 0 = none)", bounds=(0.0, 10.0)),
    Param("bumpless_decay", 0.5, "Time constant (s) of the transfer term that keeps the "
          "output continuous at a region switch (form predictive)", bounds=(0.0, 100.0)),
    Param("learn_gain", True, "Learn the plant's gain relative to the map at every sample "
          "(least squares of the model against the measurement), and scale the model and the "
          "feedforward by it (form predictive)"),
    Param("gain_limits", [0.5, 2.0], "Learnt gain within [min, max] (form predictive)",
          size=2, bounds=(0.01, 100.0)),
    Param("learn_time", 3.0, "The gain's least squares weight a sample by exp(-age / this) "
          "(s, form predictive)", bounds=(0.01, 1000.0)),
    Param("learn_fall_time", True, "Learn the time constant at 0 V during each fall at "
          "0 V (least squares of a bank of scaled models against the measurement: the fall's "
          "end, the ambient, is known) and brake and fall on it (form predictive)"),
    Param("fall_scale_limits", [0.5, 1.5], "The learnt time constant at 0 V within [min, "
          "max] x model_time_constants[0] (form predictive)", size=2, bounds=(0.05, 20.0)),
    Param("brake_threshold", 1.0, "Steps of at least this (degC) run at the actuator limit "
          "until the predictive brake (form predictive; 0 = never)", bounds=(0.0, None)),
    Param("brake_lookahead", 0.1, "The brake ends when y_p + lookahead x dx^/dt reaches the "
          "setpoint (s; the command acts over the next sample)", bounds=(0.0, 10.0)),
), title="predictive switching PI")

PARAMETERS = SWITCHING_PARAMETERS + PREDICTIVE_PARAMETERS


@dataclass(frozen=True)
class PredictiveConfig(SwitchingPIConfig):
    """A switching PI config with the plant model of form ``predictive``."""

    feedforward_temperatures: tuple[float, ...] = STAIRCASE_TEMPERATURES
    feedforward_inputs: tuple[float, ...] = STAIRCASE_INPUTS
    model_time_constants: tuple[float, ...] = MODEL_TIME_CONSTANTS
    heater_input_max: float = 4.0
    sensor_lag: float = 0.3
    transport_delay: float = 0.15
    measurement_filter: float = 0.1
    bumpless_decay: float = 0.5
    learn_gain: bool = True
    gain_min: float = 0.5
    gain_max: float = 2.0
    learn_time: float = 3.0
    learn_fall_time: bool = True
    fall_scale_min: float = 0.5
    fall_scale_max: float = 1.5
    brake_threshold: float = 1.0
    brake_lookahead: float = 0.1

    def __post_init__(self) -> None:
        object.__setattr__(self, "model_time_constants",
                           tuple(float(v) for v in self.model_time_constants))
        super().__post_init__()

    @classmethod
    def from_parameters(cls, values: dict) -> PredictiveConfig:
        base = SwitchingPIConfig.from_parameters(values)
        limits = [float(v) for v in values["gain_limits"]]
        fall = [float(v) for v in values["fall_scale_limits"]]
        return cls(**{name: getattr(base, name) for name in SwitchingPIConfig.field_names()},
                   model_time_constants=tuple(values["model_time_constants"]),
                   heater_input_max=float(values["heater_input_max"]),
                   sensor_lag=float(values["sensor_lag"]),
                   transport_delay=float(values["transport_delay"]),
                   measurement_filter=float(values["measurement_filter"]),
                   bumpless_decay=float(values["bumpless_decay"]),
                   learn_gain=bool(values["learn_gain"]),
                   gain_min=limits[0], gain_max=limits[-1],
                   learn_time=float(values["learn_time"]),
                   learn_fall_time=bool(values["learn_fall_time"]),
                   fall_scale_min=fall[0], fall_scale_max=fall[-1],
                   brake_threshold=float(values["brake_threshold"]),
                   brake_lookahead=float(values["brake_lookahead"]))

    def to_parameters(self) -> dict:
        return {**super().to_parameters(),
                "model_time_constants": list(self.model_time_constants),
                "heater_input_max": self.heater_input_max,
                "sensor_lag": self.sensor_lag, "transport_delay": self.transport_delay,
                "measurement_filter": self.measurement_filter,
                "bumpless_decay": self.bumpless_decay, "learn_gain": self.learn_gain,
                "gain_limits": [self.gain_min, self.gain_max], "learn_time": self.learn_time,
                "learn_fall_time": self.learn_fall_time,
                "fall_scale_limits": [self.fall_scale_min, self.fall_scale_max],
                "brake_threshold": self.brake_threshold,
                "brake_lookahead": self.brake_lookahead}

    def problem(self) -> str | None:
        reason = super().problem()
        if reason:
            return reason
        numbers = [*self.model_time_constants, self.heater_input_max, self.sensor_lag,
                   self.transport_delay, self.measurement_filter, self.bumpless_decay,
                   self.gain_min, self.gain_max, self.learn_time, self.fall_scale_min,
                   self.fall_scale_max, self.brake_threshold,
                   self.brake_lookahead]
        if not all(math.isfinite(v) for v in numbers):
            return "the predictive law's times, gains and bands must be finite numbers"
        fu = self.feedforward_inputs
        if not fu:
            return "form predictive needs a feedforward map (use_feedforward: true): it is " \
                   "the predictor's model"
        if any(b <= a for a, b in zip(fu, fu[1:])):
            return "form predictive needs strictly increasing feedforward_inputs (the map " \
                   "is read backwards, input -> temperature)"
        if len(self.model_time_constants) != len(fu):
            return (f"model_time_constants needs one time constant per feedforward input "
                    f"({len(fu)}), got {len(self.model_time_constants)}")
        if min(self.model_time_constants) <= 0:
            return "model_time_constants must be positive"
        if min(self.sensor_lag, self.transport_delay, self.measurement_filter,
               self.bumpless_decay, self.brake_threshold, self.brake_lookahead) < 0:
            return "the predictive law's times and bands must not be negative"
        if self.heater_input_max <= self.output_min:
            return "heater_input_max must be above output_min (the model needs some input)"
        if self.learn_time <= 0:
            return "learn_time must be positive"
        if not 0 < self.gain_min <= 1.0 <= self.gain_max:
            return f"gain_limits must satisfy 0 < min <= 1 <= max, got " \
                   f"[{self.gain_min}, {self.gain_max}]"
        if not 0 < self.fall_scale_min <= 1.0 <= self.fall_scale_max:
            return f"fall_scale_limits must satisfy 0 < min <= 1 <= max, got " \
                   f"[{self.fall_scale_min}, {self.fall_scale_max}]"
        if self.learn_fall_time and (self.fall_scale_max - self.fall_scale_min) / 0.025 > 400:
            return "fall_scale_limits span too wide a bank (at most 400 models, 0.025 apart)"
        return None

    # ---- the model -------------------------------------------------------------------------
    @property
    def delay_samples(self) -> float:
        """theta / Ts: the model's delay in samples (not rounded)."""
        return self.transport_delay / self.sample_time

    def map_temperature(self, u: float) -> float:
        """T_map(u): the feedforward map read backwards (input -> temperature), extrapolated
        with the end segments' slopes."""
        fu, ft = self.feedforward_inputs, self.feedforward_temperatures
        if u <= fu[0]:
            return ft[0] + (u - fu[0]) * (ft[1] - ft[0]) / (fu[1] - fu[0])
        if u >= fu[-1]:
            return ft[-1] + (u - fu[-1]) * (ft[-1] - ft[-2]) / (fu[-1] - fu[-2])
        return float(np.interp(u, fu, ft))

    def time_constant(self, u: float) -> float:
        """tau(u): the model's heater time constant at input ``u`` (s)."""
        return float(np.interp(u, self.feedforward_inputs, self.model_time_constants))
