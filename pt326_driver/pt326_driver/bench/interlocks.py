"""The driver's last line of defence, as plain Python (no ROS): what may reach the heater.

:class:`HeaterInterlock` decides, once per sample, the volts the DAQ writes:

* a non-finite command is refused (the previous good one stays), others are clamped to the
  output limits;
* command watchdog: no command for ``command_timeout_samples`` samples -> 0 V until a command
  arrives again;
* over-temperature trip: the raw measured signal, converted with the same calibration the
  calibration node uses, above ``trip_temperature`` -> 0 V, latched; only :meth:`reset_trip`
  clears it, and only once the temperature is below ``trip_temperature - reset_margin``;
* sensor fault: the measured signal outside ``signal_limits`` (or not a number) for
  ``sensor_fault_samples`` samples in a row -> 0 V, latched like the trip (a broken or
  unplugged thermistor reads as very cold and would otherwise get full heat);
* after a reset the heater stays off until the controller sends a fresh command;
* commands blocked (more than one commander, ``command_arbiter.py``) -> 0 V, and when they
  are obeyed again the heater stays off until a fresh command, as after a reset;
* an unknown bench state (I/O error, not yet opened) -> 0 V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pt326_driver.bench.calibration import Calibration
from pt326_sim.facts import DAQ_OUTPUT_RANGE, TRIP_TEMPERATURE_RANGE

HEATER_OFF = 0.0


@dataclass(frozen=True)
class InterlockConfig:
    output_min: float = 0.0
    output_max: float = DAQ_OUTPUT_RANGE[1]
    command_timeout_samples: int = 3
    trip_temperature: float = 75.0
    reset_margin: float = 5.0
    signal_limits: tuple[float, float] = (-5.0, 9.5)  # eq. (1): about 10 degC .. 82 degC
    sensor_fault_samples: int = 3

    def __post_init__(self) -> None:
        reason = self.problem()
        if reason:
            raise ValueError(reason)

    def problem(self) -> str | None:
        nums = (self.output_min, self.output_max, self.trip_temperature, self.reset_margin,
                *self.signal_limits)
        if not all(math.isfinite(v) for v in nums):
            return "interlock limits must be finite"
        if not DAQ_OUTPUT_RANGE[0] <= self.output_min < self.output_max <= DAQ_OUTPUT_RANGE[1]:
            return (f"output_limits must satisfy {DAQ_OUTPUT_RANGE[0]:g} <= min < max <= "
                    f"{DAQ_OUTPUT_RANGE[1]:g} V, got "
                    f"[{self.output_min}, {self.output_max}]")
        if self.command_timeout_samples < 1:
            return "command_timeout_samples must be at least 1"
        if self.reset_margin < 0:
            return "trip reset_margin must not be negative"
        if not TRIP_TEMPERATURE_RANGE[0] <= self.trip_temperature <= TRIP_TEMPERATURE_RANGE[1]:
            return (f"trip_temperature must be within {TRIP_TEMPERATURE_RANGE[0]:g}.."
                    f"{TRIP_TEMPERATURE_RANGE[1]:g} degC, got {self.trip_temperature}")
        if self.signal_limits[1] <= self.signal_limits[0]:
            return f"sensor signal limits inverted: {list(self.signal_limits)}"
        if self.sensor_fault_samples < 1:
            return "sensor_fault_samples must be at least 1"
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
        self.last_signal: float | None = None
        self.implausible_samples = 0
        self.commands_blocked = False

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

    def signal_plausible(self, v: float) -> bool:
        lo, hi = self.config.signal_limits
        return math.isfinite(v) and lo <= v <= hi

    def observe(self, measured_signal: float) -> None:
        """A raw reading of the measured signal: check the sensor and the temperature."""
        self.last_signal = measured_signal
        if not self.signal_plausible(measured_signal):
            self.implausible_samples += 1
            if self.implausible_samples >= self.config.sensor_fault_samples and not self.tripped:
                lo, hi = self.config.signal_limits
                self.tripped = True
                self.trip_reason = (f"sensor fault: measured signal {measured_signal!r} V outside "
                                    f"{lo}..{hi} V for {self.implausible_samples} samples; "
                                    "heater off until reset")
            return
        self.implausible_samples = 0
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
        if self.last_signal is None or not self.signal_plausible(self.last_signal):
            return False, (f"the measured signal is still implausible ({self.last_signal!r} V): "
                           "check the sensor")
        limit = self.config.trip_temperature - self.config.reset_margin
        t = self.last_temperature
        if t is None or t >= limit:
            now = "unknown" if t is None else f"{t:.1f} degC"
            return False, f"still too hot to reset: {now}, must be below {limit:.1f} degC"
        self.tripped = False
        self.trip_reason = ""
        self.command = HEATER_OFF  # off until the controller sends a fresh command
        return True, f"trip reset at {t:.1f} degC; heater off until the next command"

    def block_commands(self, blocked: bool) -> None:
        """Blocked: 0 V whatever the command; the command is dropped either way, so the
        heater stays off until a fresh one arrives after the block."""
        if blocked != self.commands_blocked:
            self.commands_blocked = blocked
            self.command = HEATER_OFF

    # ---- output ---------------------------------------------------------------------------
    @property
    def watchdog_expired(self) -> bool:
        return self.samples_since_command >= self.config.command_timeout_samples

    def output(self) -> float:
        """The volts to hold over the coming sample."""
        if self.tripped or self.watchdog_expired or self.commands_blocked:
            return HEATER_OFF
        c = self.config
        return min(max(self.command, c.output_min), c.output_max)  # limits may have moved
