"""tune on the paper's models (eq. 2): gains meeting the paper's specification in every region,
checked independently here with python-control; an impossible specification is refused with
the region that fails; bad model files are refused in one line."""

import control
import numpy as np
import pytest
import yaml

from pt326_driver.ros.params_files import node_values
from pt326_identification.identification.process_models import FirstOrderModel
from pt326_identification.tuning import tune

TS = 0.1
EQ2 = {"I": (9.5, 6.5), "II": (8.0, 15.0), "III": (10.0, 16.0)}
# the temperatures each region spans on the paper's bench (section III)
SPANS = {"I": [29.6, 39.5], "II": [39.5, 48.7], "III": [48.7, 59.0]}

#: these tests are of the switching PI design (the positional tuner)
POSITIONAL = ("--form", "positional")


@pytest.fixture(scope="module")
def eq2_models(tmp_path_factory):
    path = tmp_path_factory.mktemp("models") / "eq2.yaml"
    path.write_text(yaml.safe_dump({"region_bounds": [1.0, 2.0], "regions": [
        {"region": name, "K": k, "tau": tau, "theta": 0.0, "output_range": SPANS[name]}
        for name, (k, tau) in EQ2.items()]}))
    return path


@pytest.fixture(scope="module")
def eq2_tuned(eq2_models, tmp_path_factory):
    out = tmp_path_factory.mktemp("gains") / "switching_pi.yaml"
    assert tune.main([str(eq2_models), *POSITIONAL, "-o", str(out)]) == 0
    return node_values(yaml.safe_load(out.read_text()), "switching_pi")


def test_gains_meet_the_specification_on_each_eq2_model(eq2_tuned):
    for (k, tau), kp, ki in zip(EQ2.values(), eq2_tuned["kp"], eq2_tuned["ki"]):
        pi = control.c2d(control.tf([kp, ki], [1, 0]), TS, method="tustin")
        plant = control.c2d(control.tf([k], [tau, 1]), TS, method="zoh")
        info = control.step_info(control.feedback(pi * plant, 1), T=np.arange(0, 60, TS))
        assert info["RiseTime"] < 4.0, (kp, ki, info)
        assert info["Overshoot"] < 10.0, (kp, ki, info)


def test_neighbouring_gains_are_close(eq2_tuned):
    for gains in (eq2_tuned["kp"], eq2_tuned["ki"]):
        for a, b in zip(gains, gains[1:]):
            assert max(a, b) / min(a, b) <= 1.5


def test_the_switching_pi_node_loads_the_written_file(eq2_models, tmp_path):
    from pt326_control.controller_node import ControllerNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    out = tmp_path / "switching_pi.yaml"
    assert tune.main([str(eq2_models), *POSITIONAL, "--no-bench-check", "-o", str(out)]) == 0
    written = node_values(yaml.safe_load(out.read_text()), "switching_pi")
    with InProcessGraph() as graph:
        config = graph.add(ControllerNode, params_file=out).controller.config
    assert config.kp == tuple(written["kp"]) and config.ki == tuple(written["ki"])
    assert config.regions == 3 and config.region_bounds == (1.0, 2.0)
    assert config.sample_time == TS and config.output_max == pytest.approx(4.095)


def test_the_report_compares_with_eq3(eq2_models, capsys):
    loaded = tune.load_models(eq2_models)
    models = loaded.regions
    result = tune.tune(models, loaded.bounds)
    assert result.met
    assert [(r.kp, r.ki) for r in result.paper] == [(1.3, 0.11), (1.5, 0.13), (1.8, 0.12)]
    for region in result.regions:  # the realistic check: the simulated bench, saturating
        assert region.bench.rise_time_s < 4.0 and region.bench.overshoot_pct < 10.0
    report = tune.format_report(models, result, tune.Specification())
    rows = [line.split() for line in report.splitlines()]
    assert sum(r[:2] in (["I", "new"], ["II", "new"], ["III", "new"]) for r in rows) == 3
    assert sum(r[:2] == ["eq.", "(3)"] for r in rows) == 3


def test_an_impossible_rise_time_is_refused_naming_the_region(eq2_models, tmp_path, capsys):
    out = tmp_path / "gains.yaml"
    # a 1.5 s rise on a 3 degC step: region III's heater saturates (models alone would allow it)
    assert tune.main([str(eq2_models), *POSITIONAL, "--rise-time", "1.5", "-o", str(out)]) == 1
    err = capsys.readouterr().err
    assert "cannot be met" in err and "no gains written" in err
    assert "region III" in err and "actuator was at its limit" in err
    assert "region I:" not in err  # region I, fast, meets it
    assert not out.exists()


def test_a_dead_time_limit_is_explained(tmp_path, capsys):
    models = tmp_path / "slow.yaml"
    models.write_text(yaml.safe_dump({"region_bounds": [], "regions": [
        {"region": "I", "K": 9.5, "tau": 6.5, "theta": 5.0}]}))
    assert tune.main([str(models), *POSITIONAL, "--no-bench-check"]) == 1
    err = capsys.readouterr().err
    assert "region I" in err and "dead time 5.00 s" in err


@pytest.mark.parametrize("content,message", [
    ("regions: []\n", "no 'regions'"),
    ("region_bounds: [1.0]\nregions:\n- {region: I, K: 9.5, tau: 6.5}\n", "need 0 region bounds"),
    ("region_bounds: []\nregions:\n- {region: I, K: -2, tau: 6.5}\n", "positive process gain"),
    ("region_bounds: []\nregions:\n- {region: I, tau: 6.5}\n", "needs numbers K, tau"),
    ("[1, 2]\n", "mapping"),
    ("regions: [\n", "not valid YAML"),
])
def test_bad_model_files_are_refused_in_one_line(tmp_path, capsys, content, message):
    path = tmp_path / "models.yaml"
    path.write_text(content)
    assert tune.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_bad_specifications_are_refused(eq2_models, capsys):
    assert tune.main([str(eq2_models), "--rise-time", "-1"]) == 2
    assert "rise time must be a positive number" in capsys.readouterr().err
    assert tune.main([str(eq2_models), "--max-gain-ratio", "0.5"]) == 2
    assert "gain ratio" in capsys.readouterr().err


def test_lambda_tuning_is_the_imc_rule():
    kp, ki = tune.lambda_tuning(FirstOrderModel(8.0, 15.0, 0.5), 1.5)
    assert kp == pytest.approx(15.0 / (8.0 * 2.0)) and ki == pytest.approx(kp / 15.0)
