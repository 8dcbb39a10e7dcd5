"""The controller node's loop policy, for any controller, as plain Python (no ROS).

:class:`ControlLoop` stands between the topics and a :class:`~.controllers.base.Controller`:

* a setpoint that is not finite or lies outside ``setpoint_limits`` is refused (the previous
  one stays); until a first setpoint arrives every sample is answered with 0 V;
* a non-finite temperature is refused and never integrated, and so is one outside
  ``PLAUSIBLE_TEMPERATURE`` (no reading of this bench; 1e308 would overflow the derivative
  filter to infinity and hold it there);
* the law runs once per temperature sample, so with no samples it does not integrate; after
  ``temperature_timeout`` seconds without one the loop is *stale*, and when samples return the
  law forgets its history (no derivative or previous error across the gap);
* the driver's ``applied_command`` is passed on as the value the bench really held;
* a new law (``form`` changed at run time) starts from the old one's output (bumpless).

Each answer says what to publish and what to log; :meth:`health` is the diagnostics status.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pt326_control.controllers import (
    DEFAULT_FORM,
    Controller,
    all_parameters,
    forms,
    summary,
)
from pt326_control.controllers.base import LawConfig
from pt326_driver.ros.health import OK, WARN, Health
from pt326_sim.facts import DAQ_OUTPUT_RANGE, SAMPLE_TIME
from pt326_sim.parameter_schema import Param, Schema, field_schema, param

#: degC: below absolute zero or above this no sensor of a hot-air blower reads
PLAUSIBLE_TEMPERATURE = (-273.15, 1000.0)


@dataclass(frozen=True)
class LoopConfig(LawConfig):
    """The loop policy's settings, each field the one declaration of its parameter."""

    setpoint_limits: tuple[float, float] = param(
        (25.0, 70.0), "Setpoints outside [min, max] degC are refused", size=2)
    temperature_timeout: float = param(
        1.0, "Seconds without a temperature sample (on the node's clock: simulated under "
        "use_sim_time) before the loop is reported stale", bounds=(0.01, 3600.0))

    def problem(self) -> str | None:
        lo, hi = self.setpoint_limits
        if not lo < hi:
            return (f"setpoint_limits must be two finite degC, low < high; got "
                    f"{list(self.setpoint_limits)}")
        return None


def shared_parameters() -> Schema:
    """What every law reads and the loop declares, once: the actuator limits and the sample
    time (a law's config takes them as ``shared`` fields)."""
    return Schema((
        Param("output_limits", list(DAQ_OUTPUT_RANGE), "Actuator limits [min, max] (V)",
              size=2),
        Param("sample_time", SAMPLE_TIME, "Sample time of the law's discretisation (s): the "
              "driver's", read_only=True, bounds=(1e-3, 10.0)),
    ), "shared with every law")


def form_description() -> str:
    """The ``form`` parameter's description: every registered law, in its own words."""
    laws = "; ".join(f"{name}: {summary(name)}" for name in forms())
    return f"Controller law (default {DEFAULT_FORM}). {laws}"


def loop_parameters() -> Schema:
    """The loop's parameters: ``form``, its own settings (from :class:`LoopConfig`'s fields)
    and the parameters every law shares (the controllers' own come from the registry)."""
    form = Param("form", DEFAULT_FORM, form_description(), choices=forms())
    return Schema((form, *field_schema(LoopConfig), *shared_parameters()), "control loop")


def node_parameters() -> Schema:
    """Everything the controller node declares: the loop's parameters and every registered
    law's, each name once (the rule: :func:`~.controllers.all_parameters`)."""
    loop = loop_parameters()
    return loop + all_parameters(reserved=loop.names)


@dataclass(frozen=True)
class Answer:
    """What one temperature sample gives: the command to publish (None: publish nothing) and
    a line to log (None: nothing to say)."""

    output: float | None
    region: int = 0
    log: str | None = None
    warn: str | None = None


class ControlLoop:
    def __init__(self, controller: Controller, config: LoopConfig | None = None) -> None:
        self.controller = controller
        self.config = config or LoopConfig()
        self.setpoint: float | None = None
        self.applied: float | None = None  # what the driver really held (applied_command)
        self.last_step = None
        self.stale = False
        self._last_sample_at: float | None = None
        self.refused = 0  # since the last health report
        self.refused_total = 0
        self.last_refusal = ""

    # ---- inputs ---------------------------------------------------------------------------
    def _refuse(self, what: str) -> str:
        self.refused += 1
        self.refused_total += 1
        self.last_refusal = what
        return what

    def offer_setpoint(self, value: float) -> tuple[bool, str | None]:
        """(accepted, a line to log: the new setpoint or why it was refused)."""
        lo, hi = self.config.setpoint_limits
        if not math.isfinite(value):
            return False, self._refuse(f"refused non-finite setpoint {value!r}; keeping "
                                       f"{self.setpoint}")
        if not lo <= value <= hi:
            return False, self._refuse(f"refused setpoint {value} degC outside {lo}..{hi} "
                                       f"degC; keeping {self.setpoint}")
        changed = value != self.setpoint
        self.setpoint = value
        return True, f"setpoint {value} degC" if changed else None

    def offer_applied(self, value: float) -> None:
        if math.isfinite(value):
            self.applied = value

    def on_temperature(self, temperature: float, now: float) -> Answer:
        """One sample at time ``now`` (s, the node's clock): the command that answers it."""
        if not math.isfinite(temperature):
            return Answer(None, warn=self._refuse(f"refused non-finite temperature "
                                                  f"{temperature!r}; not integrated"))
        lo, hi = PLAUSIBLE_TEMPERATURE
        if not lo <= temperature <= hi:
            return Answer(None, warn=self._refuse(f"refused implausible temperature "
                                                  f"{temperature!r} degC; not integrated"))
        self._last_sample_at = now
        log = None
        if self.stale:
            self.stale = False
            self.controller.forget_history()
            log = "temperature samples are back"
        if self.setpoint is None:
            return Answer(0.0, self.controller.region, log)
        self.last_step = self.controller.update(self.setpoint, temperature, self.applied)
        return Answer(self.last_step.output, self.last_step.region, log)

    def watch(self, now: float) -> str | None:
        """Call periodically: a warning when the samples have stopped."""
        last = self._last_sample_at
        if last is not None and not self.stale and (
                now - last > self.config.temperature_timeout):
            self.stale = True
            return (f"no temperature for {self.config.temperature_timeout} s: not "
                    "integrating, not commanding")
        return None

    # ---- configuration ------------------------------------------------------------------
    def replace_controller(self, controller: Controller) -> None:
        """A new law, continuing from the old one's output and last error (no jump)."""
        last = self.last_step
        controller.reset(output=self.controller.output,
                         error=None if last is None else last.error)
        self.controller = controller
        self.last_step = None

    # ---- health -------------------------------------------------------------------------
    def health(self, form: str) -> Health:
        """The status for diagnostics; the refusal count starts again after each report."""
        timeout = self.config.temperature_timeout
        if self.stale:
            message = f"no temperature for more than {timeout} s: not integrating"
        elif self.setpoint is None:
            message = "waiting for a setpoint (answering 0 V)"
        elif self.refused:
            message = self.last_refusal
        else:
            message = f"controlling, region {self.controller.region + 1}"
        values = {"setpoint_degC": self.setpoint, "form": form,
                  "region": self.controller.region + 1, "refused_inputs": self.refused}
        if self.last_step is not None:
            values.update(self.last_step.telemetry())
        level = WARN if (self.refused or self.stale) else OK
        self.refused = 0
        return Health(level, message, values)
