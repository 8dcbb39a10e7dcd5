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
* the heater gets no more than ``heater_input_max`` (default: the plant's trainer input limit
  through its interface amplifier, ``pt326_sim.plant.PlantParams``), whatever the DAQ writes
  above it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_sim.facts import EQ2_MODELS, STAIRCASE_INPUTS, STAIRCASE_TEMPERATURES
from pt326_sim.parameter_schema import param, part, redeclared
from pt326_sim.plant import PlantParams

#: The heater's time constant at 0, 1, 2, 3 V (s): eq. (2)'s at 1, 2, 3 V; at 0 V the fall to
#: ambient (faster: 4.8 s on the simulated bench; the paper identifies no 0 V step).
MODEL_TIME_CONSTANTS = (5.0, *(tau for _, tau in EQ2_MODELS))
#: The input (DAQ V) above which the heater gets no more: the trainer's input limit through
#: its interface amplifier (the plant's trainer_input_max / amplifier_gain: 13 V / 3.25)
HEATER_INPUT_MAX = PlantParams().trainer_input_max / PlantParams().amplifier_gain


@dataclass(frozen=True)
class PredictiveConfig(SwitchingPIConfig):
    """A switching PI config with the plant model of form ``predictive``; each field the one
    declaration of its parameter."""

    # the predictor's model is the feedforward map: on by default, the paper's staircase
    feedforward_temperatures: tuple[float, ...] = redeclared(
        SwitchingPIConfig, "feedforward_temperatures", STAIRCASE_TEMPERATURES)
    feedforward_inputs: tuple[float, ...] = redeclared(
        SwitchingPIConfig, "feedforward_inputs", STAIRCASE_INPUTS)
    model_time_constants: tuple[float, ...] = param(
        MODEL_TIME_CONSTANTS, "Heater time constant (s) at each feedforward input, for the "
        "predictor and the brake (form predictive)", bounds=(0.01, None))
    heater_input_max: float = param(
        HEATER_INPUT_MAX, "The input (V) above which the heater gets no more: the trainer's "
        "input limit through its interface amplifier (form predictive's model)",
        bounds=(0.01, None))
    sensor_lag: float = param(0.3, "Sensor lag tau_s (s) the predictor compensates (form "
                              "predictive)", bounds=(0.0, 10.0))
    transport_delay: float = param(0.15, "Heater-to-sensor delay (s; any fraction of a "
                                   "sample) the predictor compensates (form predictive)",
                                   bounds=(0.0, 5.0))
    measurement_filter: float = param(0.1, "Tf (s): first-order filter of the measurement, "
                                      "compensated by the predictor (form predictive; 0 = "
                                      "none)", bounds=(0.0, 10.0))
    bumpless_decay: float = param(0.5, "Time constant (s) of the transfer term that keeps the "
                                  "output continuous at a region switch (form predictive)",
                                  bounds=(0.0, 100.0))
    learn_gain: bool = param(True, "Learn the plant's gain relative to the map at every "
                             "sample (least squares of the model against the measurement), "
                             "and scale the model and the feedforward by it (form predictive)")
    gain_min: float = part(0.5, "gain_limits", 0, "Learnt gain within [min, max] (form "
                           "predictive)", bounds=(0.01, 100.0))
    gain_max: float = part(2.0, "gain_limits", 1, bounds=(0.01, 100.0))
    learn_time: float = param(3.0, "The gain's least squares weight a sample by exp(-age / "
                              "this) (s, form predictive)", bounds=(0.01, 1000.0))
    learn_fall_time: bool = param(
        True, "Learn the time constant at 0 V during each fall at 0 V (least squares of a "
        "bank of scaled models against the measurement: the fall's end, the ambient, is "
        "known) and brake and fall on it (form predictive)")
    fall_scale_min: float = part(0.5, "fall_scale_limits", 0, "The learnt time constant at "
                                 "0 V within [min, max] x model_time_constants[0] (form "
                                 "predictive)", bounds=(0.05, 20.0))
    fall_scale_max: float = part(1.5, "fall_scale_limits", 1, bounds=(0.05, 20.0))
    brake_threshold: float = param(1.0, "Steps of at least this (degC) run at the actuator "
                                   "limit until the predictive brake (form predictive; 0 = "
                                   "never)", bounds=(0.0, None))
    brake_lookahead: float = param(0.1, "The brake ends when y_p + lookahead x dx^/dt "
                                   "reaches the setpoint (s; the command acts over the next "
                                   "sample)", bounds=(0.0, 10.0))
    brake_pulse: bool = param(
        False, "End a bang where the model, rolled forward, says a pulse at the opposite "
        "limit and then the holding input reach the setpoint within pulse_overshoot; then "
        "that pulse (bang, brake, hold: the minimum-time structure, which a slow sensor "
        "needs). Off: the bang ends at y_p + brake_lookahead dx^/dt = r (form predictive)")
    pulse_overshoot: float = param(0.3, "What the brake pulse's rollout may overshoot (% of "
                                   "the step; form predictive, brake_pulse)",
                                   bounds=(0.0, 5.0))

    def problem(self) -> str | None:
        reason = super().problem()
        if reason:
            return reason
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
        if self.heater_input_max <= self.output_min:
            return "heater_input_max must be above output_min (the model needs some input)"
        if not self.gain_min <= 1.0 <= self.gain_max:
            return f"gain_limits must satisfy 0 < min <= 1 <= max, got " \
                   f"[{self.gain_min}, {self.gain_max}]"
        if not self.fall_scale_min <= 1.0 <= self.fall_scale_max:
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
