"""The driver's interlock core: what may reach the heater, sample by sample."""

import math

import pytest

from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig

HOT_V = 7.5  # eq. (1): about 69 degC
COOL_V = 1.0  # about 40 degC


def test_commands_are_clamped_and_non_finite_ones_refused():
    il = HeaterInterlock()
    assert il.accept_command(2.0) and il.output() == 2.0
    assert il.accept_command(1e9) and il.output() == 4.095
    assert il.accept_command(-3.0) and il.output() == 0.0
    il.accept_command(1.5)
    for bad in (math.nan, math.inf, -math.inf):
        assert not il.accept_command(bad)
        assert il.output() == 1.5
    assert il.refused == 3


def test_watchdog_cuts_the_heater_after_the_timeout_and_resumes():
    il = HeaterInterlock(InterlockConfig(command_timeout_samples=3))
    il.accept_command(3.0)
    outputs = []
    for _ in range(4):
        il.sample_passed()
        outputs.append(il.output())
    assert outputs == [3.0, 3.0, 0.0, 0.0]
    il.accept_command(2.5)
    il.sample_passed()
    assert il.output() == 2.5


def test_over_temperature_trip_latches_until_reset_below_the_margin():
    il = HeaterInterlock(InterlockConfig(trip_temperature=60.0, reset_margin=5.0))
    il.accept_command(4.0)
    il.observe(HOT_V)
    assert il.tripped and il.output() == 0.0 and "over-temperature" in il.trip_reason
    il.accept_command(4.0)
    assert il.output() == 0.0  # commands do not clear it
    ok, why = il.reset_trip()
    assert not ok and "too hot" in why
    v_58 = 6.3  # eq. (1): about 58.3 degC, below the limit but within the margin
    assert 55.0 < Calibration().temperature(v_58) < 60.0
    il.observe(v_58)
    assert il.tripped and not il.reset_trip()[0]
    il.observe(COOL_V)
    assert il.tripped  # still latched after cooling
    ok, why = il.reset_trip()
    assert ok and not il.tripped
    assert il.output() == 0.0  # no jump back to the old command
    il.accept_command(2.0)
    assert il.output() == 2.0


def test_trip_uses_the_given_calibration():
    shifted = Calibration((0.072, -0.3033, 2.2459, 38.1792 + 20.0))
    il = HeaterInterlock(InterlockConfig(trip_temperature=55.0), shifted)
    il.observe(COOL_V)  # 40 degC by eq. (1), 60 by the shifted one
    assert il.tripped


@pytest.mark.parametrize("bad", [dict(output_min=-1.0), dict(output_max=5.0),
                                 dict(output_min=3.0, output_max=2.0),
                                 dict(command_timeout_samples=0), dict(reset_margin=-1.0),
                                 dict(trip_temperature=math.nan)])
def test_bad_interlock_settings_are_refused(bad):
    with pytest.raises(ValueError):
        InterlockConfig(**bad)


def test_a_broken_sensor_trips_instead_of_getting_full_heat():
    """An open thermistor or a DAQ at its rail reads as very cold: without this check the
    controller would ask for full heat and the over-temperature trip would never see it."""
    il = HeaterInterlock(InterlockConfig(sensor_fault_samples=3))
    il.accept_command(4.095)
    for v in (-10.0, -10.0):
        il.observe(v)
        assert not il.tripped  # one or two bad readings: noise, a glitch
    il.observe(math.nan)
    assert il.tripped and il.output() == 0.0 and "sensor fault" in il.trip_reason
    ok, why = il.reset_trip()
    assert not ok and "implausible" in why
    il.observe(COOL_V)
    assert il.reset_trip()[0]


def test_a_good_reading_restarts_the_sensor_fault_count():
    il = HeaterInterlock(InterlockConfig(sensor_fault_samples=3))
    for v in (-10.0, -10.0, COOL_V, -10.0, -10.0):
        il.observe(v)
    assert not il.tripped


def test_lowered_limits_apply_to_the_command_already_held():
    il = HeaterInterlock()
    il.accept_command(4.0)
    il.config = InterlockConfig(output_max=2.5)
    assert il.output() == 2.5


def test_trip_temperature_is_bounded():
    with pytest.raises(ValueError, match="20..80"):
        InterlockConfig(trip_temperature=1e6)
