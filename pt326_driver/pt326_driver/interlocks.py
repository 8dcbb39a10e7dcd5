"""The driver's last line of defence, as plain Python (no ROS): what may reach the heater.

:class:`HeaterInterlock` decides, once per sample, the volts the DAQ writes:

* a non-finite command is refused (the previous good one stays), others are clamped to the
  output limits;
* command watchdog: no command for ``command_timeout_samples`` samples -> 0 V until a command
  arrives again;
* over-temperature trip: the raw measured signal, converted with the same calibration the
  calibration node uses, above ``trip_temperature`` -> 0 V, latched; only :meth:`reset_trip`
  clears it, and only once the temperature is below ``trip_temperature - reset_margin``;
* an unknown bench state (I/O error, not yet opened) -> 0 V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .calibration import Calibration

HEATER_OFF = 0.0


@dataclass(frozen=True)
class InterlockConfig:
    output_min: float = 0.0
    output_max: float = 4.095
    command_timeout_samples: int = 3
    trip_temperature: float = 75.0
    reset_margin: float = 5.0

    def __post_init__(self) -> None:
        reason = self.problem()
        if reason:
            raise ValueError(reason)

    def problem(self) -> str | None:
        nums = (self.output_min, self.output_max, self.trip_temperature, self.reset_margin)
        if not all(math.isfinite(v) for v in nums):
            return "interlock limits must be finite"
        if not 0.0 <= self.output_min < self.output_max <= 4.095:
            return (f"output_limits must satisfy 0 <= min < max <= 4.095 V, got "
                    f"[{self.output_min}, {self.output_max}]")
        if self.command_timeout_samples < 1:
            return "command_timeout_samples must be at least 1"
        if self.reset_margin < 0:
            return "trip reset_margin must not be negative"
        return None


class HeaterInterlock:
    def __init__(self, config: InterlockConfig | None = None,
                 calibration: Calibration | None = None) -> None:
        self.config = config or InterlockConfig()
        self.calibration = calibration or Calibration()
        self.command = HEATER_OFF
        self.samples_since_command = 0
        self.refused = 0
        self.tripped = False
        self.trip_reason = ""
        self.last_temperature: float | None = None

    # ---- inputs ---------------------------------------------------------------------------
    def accept_command(self, volts: float) -> bool:
        """A command from the controller; False (and nothing changes) if it is not finite."""
        if not math.isfinite(volts):
            self.refused += 1
            return False
        c = self.config
        self.command = min(max(volts, c.output_min), c.output_max)
        self.samples_since_command = 0
        return True

    def sample_passed(self) -> None:
        """One sample went by (the watchdog counts these)."""
        self.samples_since_command += 1

    def observe(self, measured_signal: float) -> None:
        """A raw reading of the measured signal: check the over-temperature trip."""
        if not math.isfinite(measured_signal):
            return
        t = self.calibration.temperature(measured_signal)
        self.last_temperature = t
        if t > self.config.trip_temperature and not self.tripped:
            self.tripped = True
            self.trip_reason = (f"over-temperature trip: {t:.1f} degC above the "
                                f"{self.config.trip_temperature:.1f} degC limit; heater off "
                                "until reset")

    def reset_trip(self) -> tuple[bool, str]:
        """Clear a latched trip if the bench has cooled enough; (done, explanation)."""
        if not self.tripped:
            return True, "no trip to reset"
        limit = self.config.trip_temperature - self.config.reset_margin
        t = self.last_temperature
        if t is None or t >= limit:
            now = "unknown" if t is None else f"{t:.1f} degC"
            return False, f"still too hot to reset: {now}, must be below {limit:.1f} degC"
        self.tripped = False
        self.trip_reason = ""
        return True, f"trip reset at {t:.1f} degC"

    # ---- output ---------------------------------------------------------------------------
    @property
    def watchdog_expired(self) -> bool:
        return self.samples_since_command >= self.config.command_timeout_samples

    def output(self) -> float:
        """The volts to hold over the coming sample."""
        if self.tripped or self.watchdog_expired:
            return HEATER_OFF
        return self.command
