"""The interlock's thresholds, read exactly on, just below and just above each one: the
over-temperature trip (in the core and through the graph, with the controller still asking
for heat), the reset margin, the sensor-signal limits, the output clamp and the watchdog.

A trip that fires late (e.g. at ``trip_temperature + reset_margin``), a reset that works
inside the margin, or a ``>`` turned into ``>=`` fails one of these."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from test_faults import Rig  # the lock-step graph with a spying backend

from pt326_driver.bench.calibration import Calibration
from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig

#: T = V + 40: temperatures exact in floating point, so "on the threshold" is exact.
LINEAR = Calibration((1.0, 40.0), (-30.0, 50.0))


def volts_for(temperature, calibration=Calibration()):
    """The measured signal that eq. (1) (or ``calibration``) turns into ``temperature``."""
    return brentq(lambda v: calibration.temperature(v) - temperature, -3.0, 12.0, xtol=1e-14)


def heating(trip=60.0, margin=5.0, calibration=LINEAR):
    """An interlock holding 3 V; with LINEAR the plausible signal is widened to match."""
    limits = (-30.0, 50.0) if calibration is LINEAR else InterlockConfig().signal_limits
    il = HeaterInterlock(InterlockConfig(trip_temperature=trip, reset_margin=margin,
                                         signal_limits=limits), calibration)
    assert il.accept_command(3.0)
    return il


# ---- the over-temperature trip -----------------------------------------------------------
def test_on_the_trip_temperature_the_heater_stays_on():
    il = heating(trip=60.0)
    il.observe(20.0)  # exactly 60.0 degC: not above the limit
    assert il.last_temperature == 60.0
    assert not il.tripped and il.output() == 3.0


def test_just_above_the_trip_temperature_it_trips():
    il = heating(trip=60.0)
    il.observe(20.0 + 1e-9)  # 60.000000001 degC
    assert il.tripped and il.output() == 0.0
    assert il.trip_reason.startswith("over-temperature trip: 60.0 degC above the 60.0 degC")


@pytest.mark.parametrize("trip", [40.0, 60.0, 75.0, 80.0])
def test_with_eq1_the_trip_is_at_the_limit_not_later(trip):
    """On the paper's calibration: 0.01 degC below the limit heats, 0.01 degC above trips
    (the reset margin, 5 degC, plays no part in when it trips)."""
    below, above = volts_for(trip - 0.01), volts_for(trip + 0.01)
    for v, tripped in ((below, False), (above, True)):
        il = heating(trip=trip, calibration=Calibration())
        il.observe(v)
        assert il.last_temperature == pytest.approx(trip + (0.01 if tripped else -0.01),
                                                    abs=1e-9)
        assert il.tripped is tripped
        assert il.output() == (0.0 if tripped else 3.0)


def test_a_trip_latches_even_when_the_next_reading_is_below_the_limit():
    il = heating(trip=60.0)
    il.observe(20.001)
    il.observe(19.999)
    il.accept_command(3.0)
    assert il.tripped and il.output() == 0.0


# ---- the reset margin ----------------------------------------------------------------------
def test_reset_is_refused_on_the_margin_and_accepted_just_below():
    il = heating(trip=60.0, margin=5.0)
    il.observe(20.5)  # 60.5: trip
    il.observe(15.0)  # exactly 55.0 = trip - margin: still too hot
    ok, why = il.reset_trip()
    assert not ok and il.tripped
    assert why == "still too hot to reset: 55.0 degC, must be below 55.0 degC"
    il.observe(15.0 - 1e-9)
    ok, why = il.reset_trip()
    assert ok and not il.tripped
    assert il.output() == 0.0  # off until a fresh command
    il.accept_command(1.0)
    assert il.output() == 1.0


def test_with_no_margin_reset_needs_the_temperature_just_below_the_limit():
    il = heating(trip=60.0, margin=0.0)
    il.observe(20.5)
    il.observe(20.0)  # on the limit: not below it
    assert not il.reset_trip()[0]
    il.observe(19.999)
    assert il.reset_trip()[0]


# ---- the sensor-signal limits ------------------------------------------------------------
@pytest.mark.parametrize("v,plausible", [(-5.0, True), (9.5, True), (-5.0 - 1e-9, False),
                                         (9.5 + 1e-9, False), (math.nan, False)])
def test_sensor_limits_are_inclusive(v, plausible):
    il = HeaterInterlock(InterlockConfig(sensor_fault_samples=1, trip_temperature=80.0),
                         LINEAR)  # 35 .. 49.5 degC here: far from the trip
    il.accept_command(3.0)
    il.observe(v)
    assert il.signal_plausible(v) is plausible
    assert il.tripped is (not plausible)


@pytest.mark.parametrize("n", [1, 2, 3, 5])
def test_the_sensor_fault_trips_on_exactly_the_nth_implausible_reading(n):
    il = HeaterInterlock(InterlockConfig(sensor_fault_samples=n))
    il.accept_command(3.0)
    for k in range(1, n + 1):
        il.observe(9.5 + 1e-6)
        assert il.tripped is (k == n), k
        assert il.implausible_samples == k
    assert il.output() == 0.0


# ---- the output clamp and the watchdog ---------------------------------------------------
@pytest.mark.parametrize("command,held", [(0.0, 0.0), (4.095, 4.095), (-1e-12, 0.0),
                                          (4.095 + 1e-12, 4.095), (2.0, 2.0)])
def test_commands_on_and_beside_the_output_limits(command, held):
    il = HeaterInterlock()
    assert il.accept_command(command)
    assert il.output() == held


@pytest.mark.parametrize("timeout", [1, 3, 7])
def test_the_watchdog_cuts_on_exactly_the_timeout_sample(timeout):
    il = HeaterInterlock(InterlockConfig(command_timeout_samples=timeout))
    il.accept_command(2.0)
    outputs = []
    for _ in range(timeout + 1):
        il.sample_passed()
        outputs.append(il.output())
    assert outputs == [2.0] * (timeout - 1) + [0.0, 0.0]


# ---- through the graph -------------------------------------------------------------------
def test_through_the_graph_the_heater_goes_off_at_the_first_sample_above_the_trip():
    """The setpoint (55 degC) is above the trip (45 degC), so the controller keeps asking
    for heat: the heater is at 0 V from the first sample whose temperature is above 45 degC
    (read on the raw signal by the driver) and stays there; every sample before it, right up
    to a few tenths of a degree under the limit, kept heating."""
    trip = 45.0
    rig = Rig(driver_params={"trip_temperature": trip, "trip_reset_margin": 5.0})
    try:
        rig.start({"actuator_command": 1, "setpoint": 1})
        rig.setpoint(55.0)
        end = rig.driver.sim_time + 60.0
        assert rig.graph.spin_until(lambda: rig.driver.sim_time >= end - 1e-9, 120)
        temps, applied = np.array(rig.temps), np.array(rig.applied)
        commands = np.array(rig.commands)
    finally:
        rig.graph.close()
    first = int(np.argmax(temps > trip))
    assert temps[first] > trip and np.all(temps[:first] <= trip)
    assert temps[first - 1] > trip - 0.5  # the last sample before: just below the limit
    assert rig.driver.interlock.tripped
    # the samples below the limit kept the heater at the controller's (saturated) command
    assert np.all(applied[first - 20:first] == pytest.approx(4.095))
    # from the sample above the limit on: 0 V, whatever the controller asks
    assert np.all(applied[first:] == 0.0)
    assert len(applied) > first + 500
    assert np.all(commands[first:] > 1.0)  # it kept asking for heat
