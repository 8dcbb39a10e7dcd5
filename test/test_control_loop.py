"""The controller node's loop policy without ROS, for any controller."""

import math

import pytest

from pt326_control.control_loop import ControlLoop, LoopConfig
from pt326_control.controllers import ConfigError, controller_class
from pt326_control.controllers.switching_pi import SwitchingPIConfig


def make(form="positional", **loop):
    return ControlLoop(controller_class(form)(SwitchingPIConfig()), LoopConfig(**loop))


def test_zero_volts_until_a_setpoint_then_the_law():
    loop = make()
    assert loop.on_temperature(30.0, 0.0).output == 0.0 and loop.last_step is None
    assert loop.offer_setpoint(40.0) == (True, "setpoint 40.0 degC")
    assert loop.offer_setpoint(40.0) == (True, None)  # the same one again: nothing to log
    answer = loop.on_temperature(30.0, 0.1)
    assert answer.output == pytest.approx(4.095) and answer.region == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, 24.9, 70.1])
def test_bad_setpoints_are_refused_and_the_previous_one_kept(value):
    loop = make(setpoint_limits=(25.0, 70.0))
    loop.offer_setpoint(40.0)
    accepted, line = loop.offer_setpoint(value)
    assert not accepted and "refused" in line and loop.setpoint == 40.0
    assert loop.health("positional").level == 1 and loop.refused_total == 1
    assert loop.health("positional").level == 0  # each report covers the time since the last


def test_a_non_finite_temperature_is_not_answered():
    loop = make()
    loop.offer_setpoint(40.0)
    answer = loop.on_temperature(math.nan, 0.0)
    assert answer.output is None and "not integrated" in answer.warn


def test_stale_after_the_timeout_and_history_forgotten_when_samples_return():
    loop = make(temperature_timeout=1.0)
    loop.offer_setpoint(40.0)
    loop.on_temperature(39.0, 0.0)
    assert loop.watch(0.9) is None
    assert "no temperature" in loop.watch(1.1) and loop.stale
    assert loop.watch(5.0) is None  # said once
    assert loop.on_temperature(39.0, 6.0).log == "temperature samples are back"
    assert not loop.stale


def test_a_new_law_starts_from_the_old_ones_output():
    loop = make()
    loop.offer_setpoint(45.0)
    for k in range(50):
        loop.on_temperature(44.0, 0.1 * k)
    before = loop.controller.output
    loop.replace_controller(controller_class("velocity")(SwitchingPIConfig()))
    assert loop.controller.output == before
    after = loop.on_temperature(44.0, 5.1).output
    assert abs(after - before) < 0.05


def test_loop_limits_are_validated():
    with pytest.raises(ConfigError, match="low < high"):
        LoopConfig(setpoint_limits=(50.0, 40.0))
    with pytest.raises(ConfigError, match="temperature_timeout"):
        LoopConfig(temperature_timeout=0.0)
