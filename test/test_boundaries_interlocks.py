"""``interlocks``' limits on its own settings and on what it lets through, each read just
below, on and just above (the trip, its reset margin, the sensor limits, the output clamp
and the watchdog through the samples are in test_boundaries_trip.py).

Settings: output limits 0 <= min < max <= 4.095 V, trip temperature 20..80 degC inclusive,
reset margin >= 0, watchdog and sensor-fault counts >= 1, signal limits low < high."""

import math

import pytest

from pt326_driver.bench.interlocks import HeaterInterlock, InterlockConfig


def below(x):
    return math.nextafter(x, -math.inf)


def above(x):
    return math.nextafter(x, math.inf)


@pytest.mark.parametrize("changes,accepted", [
    ({"output_min": below(0.0)}, False), ({"output_min": 0.0}, True),
    ({"output_min": above(0.0)}, True),
    ({"output_max": below(4.095)}, True), ({"output_max": 4.095}, True),
    ({"output_max": above(4.095)}, False),
    ({"output_min": 1.0, "output_max": below(1.0)}, False),
    ({"output_min": 1.0, "output_max": 1.0}, False),
    ({"output_min": 1.0, "output_max": above(1.0)}, True),
    ({"trip_temperature": below(20.0)}, False), ({"trip_temperature": 20.0}, True),
    ({"trip_temperature": above(20.0)}, True),
    ({"trip_temperature": below(80.0)}, True), ({"trip_temperature": 80.0}, True),
    ({"trip_temperature": above(80.0)}, False),
    ({"reset_margin": below(0.0)}, False), ({"reset_margin": 0.0}, True),
    ({"reset_margin": above(0.0)}, True),
    ({"command_timeout_samples": 0}, False), ({"command_timeout_samples": 1}, True),
    ({"command_timeout_samples": 2}, True),
    ({"sensor_fault_samples": 0}, False), ({"sensor_fault_samples": 1}, True),
    ({"sensor_fault_samples": 2}, True),
    ({"signal_limits": (1.0, below(1.0))}, False), ({"signal_limits": (1.0, 1.0)}, False),
    ({"signal_limits": (1.0, above(1.0))}, True),
])
def test_each_setting_is_accepted_up_to_its_bound_and_refused_past_it(changes, accepted):
    if accepted:
        assert InterlockConfig(**changes).problem() is None
    else:
        with pytest.raises(ValueError):
            InterlockConfig(**changes)


@pytest.mark.parametrize("command,held", [(below(1.0), 1.0), (1.0, 1.0), (above(1.0), above(1.0)),
                                          (below(3.0), below(3.0)), (3.0, 3.0),
                                          (above(3.0), 3.0)])
def test_the_clamp_holds_a_command_within_raised_limits(command, held):
    il = HeaterInterlock(InterlockConfig(output_min=1.0, output_max=3.0))
    assert il.accept_command(command)
    assert il.command == held and il.output() == held


@pytest.mark.parametrize("new_max,out", [(below(2.0), below(2.0)), (2.0, 2.0), (above(2.0), 2.0)])
def test_limits_moved_below_the_held_command_clamp_it_at_the_next_output(new_max, out):
    il = HeaterInterlock(InterlockConfig())
    assert il.accept_command(2.0)
    il.config = InterlockConfig(output_max=new_max)  # the driver's limits changed at run time
    assert il.output() == out


@pytest.mark.parametrize("samples,off", [(2, False), (3, True), (4, True)])
def test_the_watchdog_expires_on_the_timeout_sample_and_a_command_restarts_it(samples, off):
    il = HeaterInterlock(InterlockConfig(command_timeout_samples=3))
    il.accept_command(2.0)
    for _ in range(samples):
        il.sample_passed()
    assert il.watchdog_expired == off and il.output() == (0.0 if off else 2.0)
    il.accept_command(2.5)
    assert not il.watchdog_expired and il.output() == 2.5


def test_a_fresh_interlock_is_not_blocked_so_an_unblock_changes_nothing():
    il = HeaterInterlock(InterlockConfig())
    assert il.commands_blocked is False
    il.accept_command(2.0)
    il.block_commands(False)  # the arbiter says "not blocked" at every poll
    assert il.output() == 2.0
    il.block_commands(True)
    assert il.commands_blocked is True and il.command == 0.0 and il.output() == 0.0
    il.accept_command(3.0)  # commands that still arrive while blocked
    assert il.output() == 0.0
    il.block_commands(False)  # the block lifted: off until a fresh command
    assert il.command == 0.0 and il.output() == 0.0
    il.accept_command(3.0)
    assert il.output() == 3.0
