"""The interlock's exact words and states (found by mutation testing, docs/mutation.md): the
reasons it gives (an operator reads them on /diagnostics and in the reset_trip answer), its
state before the first command, and its configuration's inclusive and exclusive bounds."""

import math

import pytest

from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HEATER_OFF, HeaterInterlock, InterlockConfig

LINEAR = Calibration((1.0, 40.0), (-30.0, 50.0))  # T = V + 40


def test_a_fresh_interlock_holds_the_heater_off_and_knows_nothing_yet():
    il = HeaterInterlock(InterlockConfig(command_timeout_samples=3))
    assert il.output() == HEATER_OFF == 0.0
    assert (il.command, il.samples_since_command, il.refused) == (0.0, 0, 0)
    assert (il.tripped, il.trip_reason) == (False, "")
    assert il.last_temperature is None and il.last_signal is None
    assert not il.watchdog_expired
    il.sample_passed()
    il.sample_passed()
    assert not il.watchdog_expired  # two samples: not yet
    il.sample_passed()
    assert il.watchdog_expired


def test_the_trip_reasons_word_for_word():
    il = HeaterInterlock(InterlockConfig(trip_temperature=60.0, signal_limits=(-30.0, 50.0)),
                         LINEAR)
    il.observe(20.5)
    assert il.trip_reason == ("over-temperature trip: 60.5 degC above the 60.0 degC limit; "
                              "heater off until reset")
    il = HeaterInterlock(InterlockConfig(sensor_fault_samples=2))
    il.observe(-7.0)
    il.observe(-7.5)
    assert il.trip_reason == ("sensor fault: measured signal -7.5 V outside -5.0..9.5 V for 2 "
                              "samples; heater off until reset")


def test_reset_answers_word_for_word_and_clears_the_state():
    il = HeaterInterlock(InterlockConfig(trip_temperature=60.0, signal_limits=(-30.0, 50.0)),
                         LINEAR)
    assert il.reset_trip() == (True, "no trip to reset")
    il.observe(20.5)
    il.observe(16.0)
    assert il.reset_trip() == (False, "still too hot to reset: 56.0 degC, must be below "
                                      "55.0 degC")
    il.observe(10.0)
    assert il.reset_trip() == (True, "trip reset at 50.0 degC; heater off until the next "
                                     "command")
    assert il.tripped is False and il.trip_reason == ""  # "tripped": False on /diagnostics
    broken = HeaterInterlock(InterlockConfig(sensor_fault_samples=1))
    broken.observe(math.nan)
    assert broken.reset_trip() == (False, "the measured signal is still implausible (nan V): "
                                          "check the sensor")


@pytest.mark.parametrize("changes,reason", [
    (dict(output_min=math.inf), "interlock limits must be finite"),
    (dict(output_min=2.0, output_max=2.0),
     "output_limits must satisfy 0 <= min < max <= 4.095 V, got [2.0, 2.0]"),
    (dict(command_timeout_samples=0), "command_timeout_samples must be at least 1"),
    (dict(reset_margin=-0.1), "trip reset_margin must not be negative"),
    (dict(trip_temperature=19.99), "trip_temperature must be within 20..80 degC, got 19.99"),
    (dict(trip_temperature=80.01), "trip_temperature must be within 20..80 degC, got 80.01"),
    (dict(signal_limits=(1.0, 1.0)), "sensor signal limits inverted: [1.0, 1.0]"),
    (dict(sensor_fault_samples=0), "sensor_fault_samples must be at least 1"),
])
def test_each_refused_setting_says_why_word_for_word(changes, reason):
    with pytest.raises(ValueError) as err:
        InterlockConfig(**changes)
    assert str(err.value) == reason


@pytest.mark.parametrize("trip", [20.0, 80.0])
def test_the_trip_temperature_range_includes_its_ends(trip):
    assert InterlockConfig(trip_temperature=trip).trip_temperature == trip
