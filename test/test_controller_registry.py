"""The registry keeps its promise: a parameter is one field plus its use (schema, node,
validation, both directions of the mapping follow), a law that declares a shared parameter
its own way does not stop the node, and `tune --form F` writes a params file or refuses in
one line for every registered form; the predictive law is tunable."""

import math
from dataclasses import dataclass

import pytest
import yaml
from rclpy.parameter import Parameter

from pt326_control import controllers
from pt326_control.control_loop import loop_parameters, node_parameters
from pt326_control.controller_node import ControllerNode
from pt326_control.controllers import ConfigError, Controller, ControlStep
from pt326_control.controllers.base import clamp
from pt326_control.controllers.positional_pi import PositionalSwitchingPI
from pt326_control.controllers.predictive_config import PredictiveConfig
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_driver.ros.in_process_graph import InProcessGraph
from pt326_driver.ros.params_files import node_values
from pt326_identification.tuning import tune
from pt326_identification.tuning.loop_checks import bench_step_check
from pt326_identification.tuning.models_check import load_models
from pt326_sim.parameter_schema import Param, ParameterError, Schema, param


# ---- a parameter: one field plus its use --------------------------------------------------
@dataclass(frozen=True)
class RateLimitedConfig(SwitchingPIConfig):
    output_rate_limit: float = param(0.0, "Largest change of the output per second (V/s; "
                                     "0 = none)", bounds=(0.0, None))


class RateLimitedPI(PositionalSwitchingPI):
    """The positional law with its output's rate limited."""

    config_type = RateLimitedConfig

    def update(self, setpoint, measurement, applied=None):
        before = self.output
        step = super().update(setpoint, measurement, applied)
        limit = self.config.output_rate_limit * self.config.sample_time
        if limit > 0:
            self._u = clamp(step.output, before - limit, before + limit)
        return ControlStep(self._u, step.region, step.error)


@pytest.fixture
def rate_limited():
    controllers.register("rate_limited", RateLimitedPI)
    yield
    controllers.unregister("rate_limited")


def test_a_new_parameter_is_one_field_plus_its_use(rate_limited):
    declared = RateLimitedPI.parameters["output_rate_limit"]
    assert (declared.default, declared.bounds, declared.type_name) == (0.0, (0.0, None),
                                                                       "double")
    assert declared.description.startswith("Largest change of the output per second")
    assert "output_rate_limit" in node_parameters()
    # validated on construction, as on the ROS path
    for bad, why in [(-1.0, "must not be negative, got -1.0"), (math.nan, "must be finite"),
                     ("fast", "must be a number")]:
        with pytest.raises(ConfigError, match=f"output_rate_limit {why}"):
            RateLimitedConfig(output_rate_limit=bad)
    with pytest.raises(ParameterError, match="output_rate_limit must not be negative"):
        node_parameters().check({"output_rate_limit": -1.0})
    # both directions of the mapping
    config = RateLimitedConfig(output_rate_limit=0.5)
    assert config.to_parameters()["output_rate_limit"] == 0.5
    assert RateLimitedPI.config_from_parameters(config.to_parameters()) == config
    # and its use
    law = RateLimitedPI(config)
    outputs = [law.update(60.0, 30.0).output for _ in range(20)]
    steps = [b - a for a, b in zip([0.0, *outputs], outputs)]
    assert max(steps) == pytest.approx(0.05) and outputs[-1] == pytest.approx(1.0)


def test_the_new_parameter_is_declared_by_the_node_and_refused_there_with_a_reason(
        rate_limited):
    with InProcessGraph() as graph:
        node = graph.add(ControllerNode, parameters={"form": "rate_limited",
                                                     "output_rate_limit": 0.5})
        assert node.get_parameter("output_rate_limit").value == 0.5
        assert node.controller.config.output_rate_limit == 0.5
        result = node.set_parameters([Parameter("output_rate_limit", value=-2.0)])[0]
        assert not result.successful
        assert "output_rate_limit must not be negative" in result.reason
        assert node.controller.config.output_rate_limit == 0.5


# ---- a law that declares a shared parameter its own way ------------------------------------
class Stubborn(Controller):
    """A law that declares the loop's output_limits and the switching laws' kp its own way."""

    parameters = Schema((Param("output_limits", [0.0, 5.0], "My own limits", size=2),
                         Param("kp", [2.0], "One gain, mine"),
                         Param("stubbornness", 1.0, "How much", bounds=(0.0, None))))

    @classmethod
    def config_from_parameters(cls, values):
        if len(values["kp"]) != 1:
            raise ConfigError("Stubborn takes one kp")
        return values["kp"][0], values["output_limits"]

    def update(self, setpoint, measurement, applied=None):
        kp, (lo, hi) = self.config
        self._u = clamp(kp * (setpoint - measurement), lo, hi)
        return ControlStep(self._u, 0, setpoint - measurement)

    def reconfigure(self, config):
        self.config = config

    def reset(self, output=0.0, error=None):
        self._u = output

    def forget_history(self):
        pass

    @property
    def output(self):
        return getattr(self, "_u", 0.0)


@pytest.fixture
def stubborn():
    controllers.register("stubborn", Stubborn)
    yield
    controllers.unregister("stubborn")


def test_a_shared_name_declared_differently_keeps_the_first_declaration(stubborn):
    """The rule: the loop's names are the loop's; among laws the first declaration holds (the
    default law's first); every difference is listed, none raises; the law still judges the
    values itself when it runs."""
    schema = node_parameters()  # no TypeError
    assert schema["output_limits"] == loop_parameters()["output_limits"]
    assert schema["kp"] == controllers.controller_class(controllers.DEFAULT_FORM).parameters["kp"]
    assert "stubbornness" in schema
    conflicts = controllers.parameter_conflicts(loop_parameters().names)
    assert conflicts == [
        "controller 'stubborn' declares output_limits, which the loop declares: the loop's "
        "declaration holds",
        "controller 'stubborn' declares kp differently from 'predictive': the declaration of "
        "'predictive' holds"]
    assert controllers.parameter_conflicts(loop_parameters().names) == conflicts
    with InProcessGraph() as graph:  # the node starts, and runs the law
        node = graph.add(ControllerNode, parameters={"form": "stubborn", "kp": [3.0]})
        assert isinstance(node.controller, Stubborn) and node.controller.config[0] == 3.0
        result = node.set_parameters([Parameter("kp", value=[1.0, 2.0])])[0]
        assert not result.successful and "Stubborn takes one kp" in result.reason


def test_the_builtin_laws_declare_their_shared_names_alike():
    assert controllers.parameter_conflicts(loop_parameters().names) == []


# ---- tune --form, for every registered form ------------------------------------------------
EQ2 = {"I": (9.5, 6.5, 0.3), "II": (8.0, 15.0, 0.4), "III": (10.0, 16.0, 0.35)}
STAIRCASE = {"I": (0.0, 1.0, 29.6), "II": (1.0, 2.0, 39.5), "III": (2.0, 3.0, 48.7)}
SPANS = {"I": [29.6, 39.5], "II": [39.5, 48.7], "III": [48.7, 59.0]}


@pytest.fixture(scope="module")
def staircase_models(tmp_path_factory):
    """The paper's eq. (2) models with a dead time, and the staircase's steps."""
    path = tmp_path_factory.mktemp("models") / "staircase.yaml"
    path.write_text(yaml.safe_dump({"region_bounds": [1.0, 2.0], "plant": "pt326", "regions": [
        {"region": name, "K": k, "tau": tau, "theta": theta, "output_range": SPANS[name],
         "steps": [dict(zip(("from", "to", "initial_output"), STAIRCASE[name]))]}
        for name, (k, tau, theta) in EQ2.items()]}))
    return path


class BangBang(Controller):
    """Full heat below the setpoint, none above: not tunable."""

    parameters = Schema((Param("bang_band", 0.5, "Band around the setpoint (degC)"),))

    @classmethod
    def config_from_parameters(cls, values):
        return values["bang_band"]

    def update(self, setpoint, measurement, applied=None):
        self._u = 4.095 if measurement < setpoint - self.config else 0.0
        return ControlStep(self._u, 0, setpoint - measurement)

    def reconfigure(self, config):
        self.config = config

    def reset(self, output=0.0, error=None):
        self._u = output

    def forget_history(self):
        pass

    @property
    def output(self):
        return getattr(self, "_u", 0.0)


@pytest.fixture
def bang_bang():
    controllers.register("bang_bang", BangBang)
    yield
    controllers.unregister("bang_bang")


def test_tune_offers_only_the_tunable_forms(bang_bang, capsys):
    assert controllers.tunable_forms() == ("positional", "velocity", "predictive")
    with pytest.raises(SystemExit):
        tune.main(["--help"])
    help_text = " ".join(capsys.readouterr().out.split())
    assert "one of the tunable: positional, velocity, predictive" in help_text
    assert "bang_bang" not in help_text


def test_tune_writes_a_file_or_refuses_in_one_line_for_every_registered_form(
        bang_bang, staircase_models, tmp_path, capsys):
    for form in controllers.forms():
        out = tmp_path / f"{form}.yaml"
        status = tune.main([str(staircase_models), "--form", form, "-o", str(out)])
        captured = capsys.readouterr()
        assert "Traceback" not in captured.err
        if controllers.controller_class(form).tuner is None:
            assert status == 2 and not out.exists()
            assert captured.err.splitlines() == [
                f"error: form {form!r} has no tuner (not tunable); tunable forms: "
                "positional, velocity, predictive"]
        elif status == 0:
            written = node_values(yaml.safe_load(out.read_text()), "switching_pi")
            assert written["form"] == form
            cls = controllers.controller_class(form)
            cls.config_from_parameters(node_parameters().check(written))
        else:  # the specification not met: said per region, nothing written
            assert status == 1 and not out.exists(), (form, captured)
            assert "the specification cannot be met" in captured.err
    assert (tmp_path / "predictive.yaml").exists() and (tmp_path / "positional.yaml").exists()
    status = tune.main([str(staircase_models), "--form", "mpc"])
    err = capsys.readouterr().err.splitlines()
    assert status == 2 and err == ["error: unknown controller form 'mpc'; known: positional, "
                                   "velocity, predictive, bang_bang"]


def test_the_predictive_tuner_makes_a_complete_config_checked_in_closed_loop(
        staircase_models, tmp_path):
    positional, predictive = tmp_path / "positional.yaml", tmp_path / "predictive.yaml"
    assert tune.main([str(staircase_models), "--form", "positional", "-o", str(positional)]) == 0
    assert tune.main([str(staircase_models), "--form", "predictive", "-o", str(predictive)]) == 0
    gains = node_values(yaml.safe_load(positional.read_text()), "switching_pi")
    values = node_values(yaml.safe_load(predictive.read_text()), "switching_pi")
    config = PredictiveConfig.from_parameters(node_parameters().check(values))
    # the positional tuner's gains, the map from the steps, tau and the dead time identified
    assert (list(config.kp), list(config.ki)) == (gains["kp"], gains["ki"])
    assert config.feedforward_inputs == (0.0, 1.0, 2.0, 3.0)
    # (each level: the mean of where a step started and where the one before it settles)
    assert config.feedforward_temperatures == pytest.approx((29.6, 39.3, 48.1, 58.7))
    assert config.model_time_constants == (6.5, 6.5, 15.0, 16.0)
    assert config.transport_delay == pytest.approx(0.35) and config.sensor_lag == 0.0
    # checked here again, on the simulated bench with the predictive law: each region's step
    for region in load_models(staircase_models).regions:
        a, b = region.check_step()
        m = bench_step_check(config, a, b, form="predictive").metrics
        assert m.rise_time_s < 4.0 and m.overshoot_pct < 10.0, (region.name, m)


def test_the_predictive_tuner_refuses_models_without_steps_in_one_line(tmp_path, capsys):
    path = tmp_path / "eq2.yaml"
    path.write_text(yaml.safe_dump({"region_bounds": [1.0, 2.0], "regions": [
        {"region": name, "K": k, "tau": tau, "theta": theta, "output_range": SPANS[name]}
        for name, (k, tau, theta) in EQ2.items()]}))
    assert tune.main([str(path), "--form", "predictive", "-o", str(tmp_path / "o.yaml")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "steady-state map" in err[0]
    assert "--form positional" in err[0] and not (tmp_path / "o.yaml").exists()
