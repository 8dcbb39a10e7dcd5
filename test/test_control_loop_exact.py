"""The controller node's loop policy, exactly: a fresh loop's state, every line and health
message word for word, the refusal counts, the plausibility and timeout boundaries, what a
new law is handed, and the loop parameters (written against the survivors of
``make mutation``)."""

import math

import pytest

from pt326_control.control_loop import (
    PLAUSIBLE_TEMPERATURE,
    ControlLoop,
    LoopConfig,
    loop_parameters,
)
from pt326_control.controllers import DEFAULT_FORM, ConfigError, forms
from pt326_control.controllers.base import ControlStep
from pt326_driver.ros.health import OK, WARN


class Law:
    """A controller that records its calls: output = setpoint - measurement, region 2."""

    def __init__(self, output=0.0, region=2):
        self.calls = []
        self._output, self._region = output, region

    @property
    def output(self):
        return self._output

    @property
    def region(self):
        return self._region

    def update(self, setpoint, measurement, applied=None):
        self.calls.append(("update", setpoint, measurement, applied))
        self._output = setpoint - measurement
        return ControlStep(output=self._output, region=self._region,
                           error=setpoint - measurement)

    def forget_history(self):
        self.calls.append(("forget",))

    def reset(self, output=0.0, error=None):
        self.calls.append(("reset", output, error))
        self._output = output


def make(law=None, **config):
    return ControlLoop(law or Law(), LoopConfig(**config))


def test_a_fresh_loop():
    loop = make()
    assert (loop.setpoint, loop.applied, loop.last_step, loop.stale, loop._last_sample_at,
            loop.refused, loop.refused_total, loop.last_refusal) == (
        None, None, None, False, None, 0, 0, "")
    assert loop.config == LoopConfig() and ControlLoop(Law()).config == LoopConfig()
    assert LoopConfig().setpoint_limits == (25.0, 70.0) and LoopConfig().temperature_timeout == 1
    health = loop.health("positional")
    assert (health.level, health.message) == (OK, "waiting for a setpoint (answering 0 V)")
    assert health.values == {"setpoint_degC": None, "form": "positional", "region": 3,
                             "refused_inputs": 0}


def test_zero_volts_before_a_setpoint_with_the_law_s_region_and_no_update():
    law = Law()
    loop = make(law)
    answer = loop.on_temperature(30.0, 0.0)
    assert (answer.output, answer.region, answer.log, answer.warn) == (0.0, 2, None, None)
    assert law.calls == [] and loop._last_sample_at == 0.0


def test_the_law_gets_setpoint_temperature_and_applied():
    law = Law()
    loop = make(law)
    loop.offer_setpoint(40.0)
    loop.offer_applied(math.nan)  # ignored
    assert loop.applied is None
    loop.on_temperature(30.0, 0.0)
    loop.offer_applied(1.5)
    answer = loop.on_temperature(35.0, 0.1)
    assert law.calls == [("update", 40.0, 30.0, None), ("update", 40.0, 35.0, 1.5)]
    assert (answer.output, answer.region, answer.log) == (5.0, 2, None)
    health = loop.health("velocity")
    assert (health.level, health.message) == (OK, "controlling, region 3")
    assert health.values == {"setpoint_degC": 40.0, "form": "velocity", "region": 3,
                             "refused_inputs": 0, "error_degC": "5.000", "output_V": "5.0000"}


def test_the_refusal_lines_word_for_word_and_their_counts():
    loop = make(setpoint_limits=(25.0, 70.0))
    assert loop.offer_setpoint(math.nan) == (
        False, "refused non-finite setpoint nan; keeping None")
    loop.offer_setpoint(40.0)
    assert loop.offer_setpoint(70.5) == (
        False, "refused setpoint 70.5 degC outside 25.0..70.0 degC; keeping 40.0")
    assert loop.offer_setpoint(25.0) == (True, "setpoint 25.0 degC")  # the ends are allowed
    assert loop.offer_setpoint(70.0) == (True, "setpoint 70.0 degC")
    answer = loop.on_temperature(math.inf, 0.0)
    assert (answer.output, answer.warn) == (
        None, "refused non-finite temperature inf; not integrated")
    answer = loop.on_temperature(1e308, 0.0)
    assert (answer.output, answer.warn) == (
        None, "refused implausible temperature 1e+308 degC; not integrated")
    assert (loop.refused, loop.refused_total) == (4, 4)
    assert loop.last_refusal == "refused implausible temperature 1e+308 degC; not integrated"
    assert loop._last_sample_at is None  # refused samples are not samples
    health = loop.health("positional")
    assert (health.level, health.message) == (WARN, loop.last_refusal)
    assert health.values["refused_inputs"] == 4
    assert (loop.refused, loop.refused_total) == (0, 4)
    assert loop.health("positional").level == OK


@pytest.mark.parametrize("temperature", [PLAUSIBLE_TEMPERATURE[0], PLAUSIBLE_TEMPERATURE[1],
                                         -273.0, 999.0])
def test_the_plausible_range_is_closed(temperature):
    law = Law()
    loop = make(law)
    loop.offer_setpoint(40.0)
    assert loop.on_temperature(temperature, 0.0).output == 40.0 - temperature


@pytest.mark.parametrize("temperature", [-273.16, 1000.01])
def test_just_outside_the_plausible_range_is_refused(temperature):
    law = Law()
    loop = make(law)
    loop.offer_setpoint(40.0)
    assert loop.on_temperature(temperature, 0.0).output is None and law.calls == []


def test_stale_lines_and_health_word_for_word_and_the_timeout_boundary():
    law = Law()
    loop = make(law, temperature_timeout=2.0)
    assert loop.watch(100.0) is None  # no sample yet: never stale
    loop.offer_setpoint(40.0)
    loop.on_temperature(39.0, 1.0)
    assert loop.watch(3.0) is None and not loop.stale  # exactly the timeout
    assert loop.watch(3.01) == "no temperature for 2.0 s: not integrating, not commanding"
    assert loop.stale and loop.watch(4.0) is None
    health = loop.health("positional")
    assert (health.level, health.message) == (
        WARN, "no temperature for more than 2.0 s: not integrating")
    answer = loop.on_temperature(39.5, 5.0)
    assert answer.log == "temperature samples are back" and answer.output == 0.5
    assert law.calls[-2:] == [("forget",), ("update", 40.0, 39.5, None)]
    assert loop.stale is False and loop.on_temperature(39.5, 5.1).log is None
    assert law.calls.count(("forget",)) == 1


def test_stale_without_a_setpoint_still_says_samples_are_back():
    loop = make(temperature_timeout=1.0)
    loop.on_temperature(30.0, 0.0)
    loop.watch(2.0)
    answer = loop.on_temperature(30.0, 2.5)
    assert (answer.output, answer.log) == (0.0, "temperature samples are back")


def test_a_new_law_gets_the_old_output_and_last_error():
    old, new = Law(), Law()
    loop = make(old)
    loop.offer_setpoint(40.0)
    loop.on_temperature(37.0, 0.0)
    loop.replace_controller(new)
    assert new.calls == [("reset", 3.0, 3.0)] and loop.controller is new
    assert loop.last_step is None
    newer = Law()
    loop.replace_controller(newer)  # no step of its own yet: no error to hand on
    assert newer.calls == [("reset", 3.0, None)]


def test_loop_config_messages():
    with pytest.raises(ConfigError) as caught:
        LoopConfig(setpoint_limits=(50.0, 40.0))
    assert str(caught.value) == ("setpoint_limits must be two finite degC, low < high; got "
                                 "[50.0, 40.0]")
    for bad in [(math.nan, 40.0), (20.0, math.inf), (40.0, 40.0)]:
        with pytest.raises(ConfigError, match="setpoint_limits"):
            LoopConfig(setpoint_limits=bad)
    for bad, why in [(0.0, "must be within 0.01..3600, got 0.0"),
                     (-1.0, "must be within 0.01..3600, got -1.0"),
                     (1e-6, "must be within 0.01..3600, got 1e-06"),
                     (math.nan, "must be finite, got nan"), (math.inf, "must be finite, got inf")]:
        with pytest.raises(ConfigError) as caught:
            LoopConfig(temperature_timeout=bad)
        assert str(caught.value) == f"temperature_timeout {why}"
    with pytest.raises(ConfigError) as caught:
        LoopConfig(setpoint_limits=(30.0, 40.0, 50.0))
    assert str(caught.value) == "setpoint_limits must hold 2 values, got 3: [30.0, 40.0, 50.0]"
    LoopConfig(setpoint_limits=(-1.0, 0.0), temperature_timeout=0.01)


def test_from_parameters():
    config = LoopConfig.from_parameters({"setpoint_limits": [30, 60],
                                         "temperature_timeout": 2})
    assert config == LoopConfig((30.0, 60.0), 2.0)
    assert isinstance(config.setpoint_limits[0], float)
    assert isinstance(config.temperature_timeout, float)
    with pytest.raises(ConfigError) as caught:
        LoopConfig.from_parameters({"setpoint_limits": [30, 40, 50], "temperature_timeout": 1})
    assert str(caught.value) == "setpoint_limits must hold 2 values, got 3: [30.0, 40.0, 50.0]"


def test_the_loop_parameters():
    schema = loop_parameters()
    assert schema.defaults() == {"form": DEFAULT_FORM, "setpoint_limits": [25.0, 70.0],
                                 "temperature_timeout": 1.0, "output_limits": [0.0, 4.095],
                                 "sample_time": 0.1}
    assert DEFAULT_FORM == "predictive"  # the main job's law (params/pt326.yaml)
    assert schema.title == "control loop"
    by_name = {p.name: p for p in schema.params}
    assert by_name["form"].choices == forms()
    assert by_name["setpoint_limits"].size == 2
    assert by_name["temperature_timeout"].bounds == (0.01, 3600.0)
    assert "refused" in by_name["setpoint_limits"].description


def test_the_loop_parameters_descriptions_word_for_word():
    by_name = {p.name: p.description for p in loop_parameters().params}
    assert by_name == {
        "form": "Controller law (default predictive). positional: the paper's three PI laws "
                "with the integrator in volts, anti-windup, setpoint feedforward and a "
                "derivative on the measurement; velocity: the paper's eq. 3 as published, the "
                "incremental difference equation; predictive: the three PI laws on the "
                "Smith-predicted temperature, with a predictive brake and a learnt gain",
        "setpoint_limits": "Setpoints outside [min, max] degC are refused",
        "temperature_timeout": "Seconds without a temperature sample (on the node's clock: "
                               "simulated under use_sim_time) before the loop is reported stale",
        "output_limits": "Actuator limits [min, max] (V)",
        "sample_time": "Sample time of the law's discretisation (s): the driver's",
    }
    assert "ours" not in by_name["form"]
    assert all(f"{name}: " in by_name["form"] for name in forms())
