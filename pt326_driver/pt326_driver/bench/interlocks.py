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
* an unknown bench state (I/O error, not yet opened) -> 0 V;
* held off (:meth:`hold_heater_off`: the driver's ``~/hold_heater_off``, an instructor's
  "heater off" for one bench or the lab) -> 0 V whatever the command, until released; on
  release the heater stays off until a fresh command arrives, as after a reset;
* temperature cross-check (:class:`TemperatureCrossCheck`): the ``temperature`` the loop
  sees, against the driver's own conversion of the same samples; more than
  ``cross_check_margin`` apart in ``cross_check_samples`` samples in a row (one second) ->
  0 V, latched like the trip, the reason naming both values. A calibration changed into
  another curve, or a calibration node started with another params file, would otherwise
  steer the loop to a temperature it does not have, under the trip. :meth:`reset_trip`
  clears it only once the two agree again.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from pt326_driver.bench.calibration import Calibration
from pt326_sim.facts import DAQ_OUTPUT_RANGE, TRIP_TEMPERATURE_RANGE

HEATER_OFF = 0.0
#: Samples back a published temperature may belong to: the calibration node converts sample k
#: after the driver published it, and the answer can arrive after sample k+1 (lock-step) or a
#: few samples late (a loaded machine). Over 4 samples (0.4 s) the PT326's air moves less than
#: 1 degC (at most about 2.5 degC/s: eq. (2), 4 V into region III's 10 degC/V over 16 s), well
#: inside the margin, so the lag never looks like a disagreement.
CROSS_CHECK_LAG_SAMPLES = 4


@dataclass(frozen=True)
class InterlockConfig:
    output_min: float = 0.0
    output_max: float = DAQ_OUTPUT_RANGE[1]
    command_timeout_samples: int = 3
    trip_temperature: float = 75.0
    reset_margin: float = 5.0
    signal_limits: tuple[float, float] = (-5.0, 9.5)  # eq. (1): about 10 degC .. 82 degC
    sensor_fault_samples: int = 3
    cross_check_margin: float = 2.0  # degC
    cross_check_samples: int = 10  # one second at the paper's 0.1 s

    def __post_init__(self) -> None:
        reason = self.problem()
        if reason:
            raise ValueError(reason)

    def problem(self) -> str | None:
        nums = (self.output_min, self.output_max, self.trip_temperature, self.reset_margin,
                *self.signal_limits, self.cross_check_margin)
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
        if self.cross_check_margin <= 0:
            return "the temperature cross-check margin must be positive"
        if self.cross_check_samples < 1:
            return "cross_check_samples must be at least 1"
        return None


class TemperatureCrossCheck:
    """The temperature the loop sees against the driver's own conversion of the same samples.

    :meth:`sample` takes the driver's conversion of each new sample; :meth:`published` each
    temperature that arrives on ``temperature``. A published value is compared with the
    driver's conversions of the last ``CROSS_CHECK_LAG_SAMPLES + 1`` samples, the closest one
    counting (the one it belongs to is among them, whatever the lag). A sample in which a
    published value was more than ``margin`` from all of them is a disagreeing sample;
    ``samples`` of them in a row fail the check. A sample with only agreeing values ends the
    run; a sample with none (nothing arrived, or not yet) neither counts nor ends it. So the
    one-sample lag of lock-step never fails it, nor the start (nothing to compare before the
    first temperature), and a second calibration node beside the right one does (each of its
    samples brings a disagreeing value)."""

    def __init__(self, margin: float, samples: int) -> None:
        self.margin, self.samples = margin, samples
        self.own: deque[float] = deque(maxlen=CROSS_CHECK_LAG_SAMPLES + 1)
        self.disagreeing_samples = 0  # in a row
        self._current: bool | None = None  # this sample: None no value, True a disagreement
        self.last_published: float | None = None
        self.last_own: float | None = None  # the conversion closest to the last published
        self.disagrees = False  # the last published value was outside the margin

    def sample(self, own_temperature: float) -> None:
        """The driver's conversion of a new sample: the previous sample's verdict is in."""
        if self._current is False:
            self.disagreeing_samples = 0
        self._current = None
        self.own.append(own_temperature)

    def published(self, temperature: float) -> bool:
        """A temperature from ``temperature``; True when this value fails the check."""
        if not self.own:
            return False  # no sample of ours yet: nothing it can belong to
        self.last_published = temperature
        if math.isfinite(temperature):
            self.last_own = min(self.own, key=lambda t: abs(t - temperature))
            self.disagrees = abs(temperature - self.last_own) > self.margin
        else:
            self.last_own, self.disagrees = self.own[-1], True
        if not self.disagrees:
            if self._current is None:
                self._current = False
            return False
        if self._current is not True:
            self._current = True
            self.disagreeing_samples += 1
        return self.disagreeing_samples >= self.samples

    def reset(self) -> None:
        self.disagreeing_samples = 0
        self._current = None

    def reason(self) -> str:
        return (f"temperature cross-check: temperature says {self.last_published:.2f} degC, "
                f"the driver's conversion of the measured signal {self.last_own:.2f} degC, "
                f"more than {self.margin:g} degC apart for {self.disagreeing_samples} samples "
                "(calibration's coefficients must equal the driver's "
                "calibration_coefficients); heater off until reset")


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
        self.cross_check = TemperatureCrossCheck(self.config.cross_check_margin,
                                                 self.config.cross_check_samples)
        self.trip_cause = ""  # "temperature", "sensor" or "cross-check" while tripped
        self.held_by = ""  # who or why holds the heater at 0 V ("": not held)

    def configure(self, config: InterlockConfig, calibration: Calibration) -> None:
        """New settings (a parameter set): the cross-check keeps its history."""
        self.config, self.calibration = config, calibration
        self.cross_check.margin = config.cross_check_margin
        self.cross_check.samples = config.cross_check_samples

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
        """One sample went by (the watchdog counts these, except while commands are blocked:
        then the block, not a missing command, holds 0 V)."""
        if not self.commands_blocked:
            self.samples_since_command += 1

    def signal_plausible(self, v: float) -> bool:
        lo, hi = self.config.signal_limits
        return math.isfinite(v) and lo <= v <= hi

    def observe(self, measured_signal: float) -> None:
        """A raw reading of the measured signal: check the sensor and the temperature."""
        self.last_signal = measured_signal
        if math.isfinite(measured_signal):  # what the calibration node converts too
            self.cross_check.sample(self.calibration.temperature(measured_signal))
        if not self.signal_plausible(measured_signal):
            self.implausible_samples += 1
            if self.implausible_samples >= self.config.sensor_fault_samples and not self.tripped:
                lo, hi = self.config.signal_limits
                self.tripped, self.trip_cause = True, "sensor"
                self.trip_reason = (f"sensor fault: measured signal {measured_signal!r} V outside "
                                    f"{lo}..{hi} V for {self.implausible_samples} samples; "
                                    "heater off until reset")
            return
        self.implausible_samples = 0
        t = self.calibration.temperature(measured_signal)
        self.last_temperature = t
        if t > self.config.trip_temperature and not self.tripped:
            self.tripped, self.trip_cause = True, "temperature"
            self.trip_reason = (f"over-temperature trip: {t:.1f} degC above the "
                                f"{self.config.trip_temperature:.1f} degC limit; heater off "
                                "until reset")

    def observe_published(self, temperature: float) -> None:
        """A temperature from the ``temperature`` topic: the cross-check (trips when it fails)."""
        if self.cross_check.published(temperature) and not self.tripped:
            self.tripped, self.trip_cause = True, "cross-check"
            self.trip_reason = self.cross_check.reason()

    def reset_trip(self) -> tuple[bool, str]:
        """Clear a latched trip if the bench has cooled enough (and, after a cross-check trip,
        the published temperature agrees again); (done, explanation)."""
        if not self.tripped:
            return True, "no trip to reset"
        cc = self.cross_check
        if self.trip_cause == "cross-check" and cc.disagrees:
            return False, (f"the published temperature ({cc.last_published:.2f} degC) still "
                           f"differs from the driver's conversion ({cc.last_own:.2f} degC) by "
                           f"more than {cc.margin:g} degC: make the calibrations equal first")
        if self.last_signal is None or not self.signal_plausible(self.last_signal):
            return False, (f"the measured signal is still implausible ({self.last_signal!r} V): "
                           "check the sensor")
        limit = self.config.trip_temperature - self.config.reset_margin
        t = self.last_temperature
        if t is None or t >= limit:
            now = "unknown" if t is None else f"{t:.1f} degC"
            return False, f"still too hot to reset: {now}, must be below {limit:.1f} degC"
        self.tripped = False
        self.trip_reason = self.trip_cause = ""
        self.cross_check.reset()
        self.command = HEATER_OFF  # off until the controller sends a fresh command
        return True, f"trip reset at {t:.1f} degC; heater off until the next command"

    def block_commands(self, blocked: bool) -> None:
        """Blocked: 0 V whatever the command; the command is dropped either way, so the
        heater stays off until a fresh one arrives after the block."""
        if blocked != self.commands_blocked:
            self.commands_blocked = blocked
            self.command = HEATER_OFF
            self.samples_since_command = 0  # the watchdog counts from the change

    @property
    def held(self) -> bool:
        return bool(self.held_by)

    def hold_heater_off(self, hold: bool, by: str = "a hold_heater_off call"
                        ) -> tuple[bool, str]:
        """Hold 0 V until released (``hold``), or release; (done, explanation). Holding
        drops the command, so after the release the heater stays off until a fresh one."""
        if hold:
            if self.held:
                return True, f"already holding 0 V: held by {self.held_by}"
            self.held_by = by or "a hold_heater_off call"
            self.command = HEATER_OFF
            return True, f"holding 0 V: held by {self.held_by}; release to heat again"
        if not self.held:
            return True, "not held"
        was, self.held_by = self.held_by, ""
        self.command = HEATER_OFF  # off until the controller sends a fresh command
        return True, f"released (was held by {was}); heater off until the next command"

    # ---- output ---------------------------------------------------------------------------
    @property
    def watchdog_expired(self) -> bool:
        return self.samples_since_command >= self.config.command_timeout_samples

    def output(self) -> float:
        """The volts to hold over the coming sample."""
        if self.tripped or self.held or self.watchdog_expired or self.commands_blocked:
            return HEATER_OFF
        c = self.config
        return min(max(self.command, c.output_min), c.output_max)  # limits may have moved
