"""What the paper's switching PI laws share (eq. 3): the config, its parameters, the regions.

Plain Python; no ROS. One PI law per input region, the law picked by the region of the
*previous* actuator value, as in the paper's Fig. 6::

    region I   : u[k-1] <  b1
    region II  : b1 <= u[k-1] < b2
    region III : u[k-1] >= b2

with a hysteresis band ``h``: the region changes only once ``u[k-1]`` is ``h`` past a bound, so
noise on the actuator cannot chatter between two laws. Each law is C_i(s) = Kp_i + Ki_i / s,
discretised by Tustin at Ts: C_i(z) = Kp_i + Ki_i Ts/2 (z + 1)/(z - 1). Two implementations of
that transfer function, both equal to ``control.c2d(Kp + Ki/s, Ts, 'tustin')`` while
unsaturated:

* :class:`~.positional_pi.PositionalSwitchingPI` (form ``positional``, the default): the
  integrator is its own state in volts, with anti-windup, bumpless switching, setpoint
  feedforward and an optional derivative on the measurement;
* :class:`~.velocity_pi.VelocitySwitchingPI` (form ``velocity``): the paper's literal
  incremental difference equation, kept for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from scipy.interpolate import interp1d

from pt326_control.controllers.base import Controller, ControlStep, LawConfig, clamp
from pt326_sim.facts import (
    DAQ_OUTPUT_RANGE,
    EQ3_KI,
    EQ3_KP,
    REGION_BOUNDS,
    SAMPLE_TIME,
    STAIRCASE_INPUTS,
    STAIRCASE_TEMPERATURES,
)
from pt326_sim.parameter_schema import param, shared

#: Recommended derivative on the measurement, a little under the plant's air-path lag plus
#: delay (0.39 s): it removes most of the overshoot fast steps get from that lag
#: (bench/control_quality.py; params/pt326.yaml sets it). The config's default is 0, the
#: paper's PI.
RECOMMENDED_DERIVATIVE_TIME = 0.2


@dataclass(frozen=True)
class SwitchingPIConfig(LawConfig):
    """Everything that defines a switching PI law, each field the one declaration of its
    parameter (:func:`~pt326_sim.parameter_schema.param`). Defaults: the paper's eq. (3)."""

    kp: tuple[float, ...] = param(EQ3_KP, "Proportional gain per region (V/degC), region I "
                                  "first", bounds=(0.0, None))
    ki: tuple[float, ...] = param(EQ3_KI, "Integral gain per region (V/(degC s))",
                                  bounds=(0.0, None))
    region_bounds: tuple[float, ...] = param(
        REGION_BOUNDS, "Actuator volts between regions (one fewer than gains), increasing")
    output_min: float = shared(DAQ_OUTPUT_RANGE[0], "output_limits", 0)
    output_max: float = shared(DAQ_OUTPUT_RANGE[1], "output_limits", 1)
    sample_time: float = shared(SAMPLE_TIME)
    hysteresis: float = param(0.05, "Band around each region bound the previous actuator "
                              "value must cross (V)", bounds=(0.0, None))
    feedforward_temperatures: tuple[float, ...] = param(
        (), "Steady-state map: temperatures (degC), increasing (default: the paper's "
        "staircase)", switch="use_feedforward", empty_default=STAIRCASE_TEMPERATURES,
        switch_description="Preset the integrator from the steady-state map on setpoint "
        "changes (positional form)")
    feedforward_inputs: tuple[float, ...] = param(
        (), "Steady-state map: the input that holds each temperature (V)",
        switch="use_feedforward", empty_default=STAIRCASE_INPUTS)
    derivative_time: float = param(0.0, "Td (s): the P path sees y + Td dy/dt (positional "
                                   "form; 0 = the paper's PI)", bounds=(0.0, None))
    derivative_filter: float = param(0.3, "Tf (s): first-order filter of dy/dt",
                                     bounds=(0.0, None))

    def to_parameters(self) -> dict:
        """The node's parameter values that give this config (what ``tune`` writes).

        A ROS parameter cannot hold an empty list, so one region is written as two with the
        same gains and the bound at the top of the output range: the same law."""
        values = super().to_parameters()
        if not self.region_bounds:
            values.update(kp=list(self.kp) * 2, ki=list(self.ki) * 2,
                          region_bounds=[self.output_max])
        return values

    def problem(self) -> str | None:
        """Why this configuration is unusable as a whole, or None (each field's own checks,
        finite and within its bounds, ran before)."""
        if not self.kp:
            return "kp must hold at least one gain"
        if len(self.ki) != len(self.kp):
            return f"kp and ki must have the same length (got {len(self.kp)} and {len(self.ki)})"
        if len(self.region_bounds) != len(self.kp) - 1:
            return (f"region_bounds must have one entry fewer than the gains "
                    f"({len(self.kp)} regions need {len(self.kp) - 1} bounds, "
                    f"got {len(self.region_bounds)})")
        b = self.region_bounds
        if any(y <= x for x, y in zip(b, b[1:])):
            return f"region_bounds must be strictly increasing, got {list(b)}"
        if self.output_max <= self.output_min:
            return (f"output limits inverted: output_min {self.output_min} must be below "
                    f"output_max {self.output_max}")
        if self.sample_time <= 0:
            return "sample_time must be positive"
        if b and 2 * self.hysteresis >= min([y - x for x, y in zip(b, b[1:])] or [math.inf]):
            return "hysteresis must be less than half the distance between region bounds"
        return self._feedforward_problem()

    def _feedforward_problem(self) -> str | None:
        ft, fu = self.feedforward_temperatures, self.feedforward_inputs
        if len(ft) != len(fu):
            return (f"feedforward_temperatures and feedforward_inputs must have the same "
                    f"length (got {len(ft)} and {len(fu)})")
        if len(ft) == 1:
            return "a feedforward map needs at least two points (or none)"
        if any(b <= a for a, b in zip(ft, ft[1:])):
            return "feedforward_temperatures must be strictly increasing"
        if any(b < a for a, b in zip(fu, fu[1:])):
            return "feedforward_inputs must not decrease as the temperature rises"
        if fu and (min(fu) < self.output_min or max(fu) > self.output_max):
            return "feedforward_inputs must lie within the output limits"
        return None

    def feedforward(self, temperature: float) -> float | None:
        """u_ff(temperature) within the output limits, or None without a map."""
        if not self.feedforward_temperatures:
            return None
        u = float(interp1d(self.feedforward_temperatures, self.feedforward_inputs,
                           fill_value="extrapolate")(temperature))
        return clamp(u, self.output_min, self.output_max)

    def clamp(self, u: float) -> float:
        return clamp(u, self.output_min, self.output_max)

    @property
    def regions(self) -> int:
        return len(self.kp)

    def with_changes(self, **changes) -> SwitchingPIConfig:
        """A new validated config; raises :class:`ConfigError` with the reason if it is bad."""
        return replace(self, **changes)



@dataclass(frozen=True)
class SwitchingPIStep(ControlStep):
    """One update of a switching PI law."""

    proportional: float = 0.0  # Kp (e[k] - Td d[k]) (positional form; 0 for the velocity form)
    integral: float = 0.0  # I[k] after anti-windup (positional; u[k] for the velocity form)
    unsaturated: float = 0.0  # v[k] before the clamp
    switched: bool = False  # the region changed at this sample

    def telemetry(self) -> dict[str, object]:
        return {**super().telemetry(), "proportional_V": f"{self.proportional:.4f}",
                "integral_V": f"{self.integral:.4f}",
                "saturated": self.unsaturated != self.output}


def region_of(u: float, bounds: tuple[float, ...], current: int, hysteresis: float) -> int:
    """The region for a previous actuator value ``u``, moving from ``current`` only once ``u``
    is more than ``hysteresis`` past a bound."""
    region = current
    while region < len(bounds) and u >= bounds[region] + hysteresis:
        region += 1
    while region > 0 and u < bounds[region - 1] - hysteresis:
        region -= 1
    return region


class SwitchingLaw(Controller):
    """The region bookkeeping every switching form shares."""

    config_type = SwitchingPIConfig
    tuner = "pt326_identification.tuning.switching_tuner:tune_switching"
    config: SwitchingPIConfig

    def __init__(self, config: SwitchingPIConfig | None = None) -> None:
        super().__init__(config or SwitchingPIConfig())
        self.reset()

    def reset(self, output: float = 0.0, error: float | None = None) -> None:
        """Start again from ``output`` volts (clamped) in the region of that output, with
        ``error`` as the previous error (None: from rest)."""
        c = self.config
        self._u = c.clamp(float(output))
        self._e_prev: float | None = error
        self._region = region_of(self._u, c.region_bounds, 0, 0.0)

    def forget_history(self) -> None:
        self._e_prev = None

    @property
    def output(self) -> float:
        return self._u

    @property
    def region(self) -> int:
        return self._region

    def reconfigure(self, config: SwitchingPIConfig) -> None:
        self.config = config
        self._region = min(self._region, config.regions - 1)
        self._u = config.clamp(self._u)

    def _track_applied(self, applied: float | None) -> bool:
        """Take the bench's applied value as u[k-1]; True if the bench held the heater
        elsewhere than this law's last output (watchdog, trip, limits)."""
        if applied is None or not math.isfinite(applied):
            return False
        limited = abs(applied - self._u) > 1e-3
        self._u = self.config.clamp(applied)
        return limited
