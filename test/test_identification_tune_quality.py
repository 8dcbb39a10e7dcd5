"""tune reads what identify said: it refuses (or, with --force, warns loudly about) models that
fit poorly or carry warnings, naming the option that fixes it; a recording that is not of a
PT326 is checked on the identified models themselves, not on the simulated PT326."""

import numpy as np
import pytest
import yaml

from pt326_driver.ros.params_files import node_values
from pt326_identification.identification import identify
from pt326_identification.identification.process_models import (
    FirstOrderModel,
    TwoLagModel,
    simulate,
)
from pt326_identification.tuning import tune

HEATER_OPTIONS = ["--output-limits", "0", "100", "--sample-time", "1", "--rise-time", "120"]

#: these tests are of the switching PI design (the positional tuner)
POSITIONAL = ("--form", "positional")


def write_csv(path, t, u, y, header="time_s,Q1 [%],T1 [degC]"):
    path.write_text(header + "\n" + "\n".join(f"{a:g},{b:g},{c:.5f}" for a, b, c in zip(t, u, y)))
    return path


@pytest.fixture(scope="module")
def heater_models(tmp_path_factory):
    """A lab heater (not a PT326): 0 -> 50 % at t = 0, K 0.7 degC/%, tau 146 s, theta 19 s."""
    d = tmp_path_factory.mktemp("heater")
    n, ts = 800, 1.0
    u = np.where(np.arange(n) >= 20, 50.0, 0.0)
    y = simulate(FirstOrderModel(0.7, 146.0, 19.0), u, ts, 0.0, 23.0)
    y = y + np.random.default_rng(0).normal(0, 0.1, n)
    csv = write_csv(d / "heater.csv", np.arange(n) * ts - 20, u, y)
    assert identify.main([str(csv), "-o", str(d / "models.yaml")]) == 0
    return d / "models.yaml"


def test_a_recording_not_of_a_pt326_is_checked_on_its_identified_model(heater_models, tmp_path,
                                                                          capsys):
    models = yaml.safe_load(heater_models.read_text())
    assert models["plant"] == "other" and models["region_bounds"] == []
    assert models["output_unit"] == "degC" and models["input_unit"] == "%"
    out = tmp_path / "pi.yaml"
    assert tune.main([str(heater_models), *POSITIONAL, *HEATER_OPTIONS, "--no-feedforward",
                      "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "identified model, one step in the region" in text and "simulated bench" not in text
    row = next(line for line in text.splitlines() if line.strip().startswith("I "))
    cells = row.split("|")
    # one region, no feedforward, no saturation: the plant check is the linear loop exactly
    assert cells[1].split() == cells[2].split()[1:]
    params = node_values(yaml.safe_load(out.read_text()), "switching_pi")
    # one region, written as two equal laws split at the top of the output range (a ROS
    # parameter cannot hold an empty list)
    assert params["output_limits"] == [0.0, 100.0] and params["region_bounds"] == [100.0]
    assert params["kp"][0] == params["kp"][1] and params["ki"][0] == params["ki"][1]
    assert "/**/switching_pi" in out.read_text()


def test_what_the_linear_loop_leaves_out_is_named_when_the_model_check_fails(heater_models,
                                                                           capsys):
    assert tune.main([str(heater_models), *POSITIONAL, *HEATER_OPTIONS]) == 1
    err = capsys.readouterr().err
    assert "on the identified model" in err and "--no-feedforward" in err
    assert "bench" not in err


@pytest.fixture(scope="module")
def two_mode_models(tmp_path_factory):
    d = tmp_path_factory.mktemp("two_modes")
    ts = 0.1
    u = np.repeat([0.0, 1.0, 3.0, 2.0, 4.0, 1.0, 2.5], 400)
    y = simulate(TwoLagModel(4.25, 0.7, 0.75, 30.0, 0.2), u, ts, 0.0, 25.0)
    y = y + np.random.default_rng(1).normal(0, 0.05, len(u))
    csv = write_csv(d / "duct.csv", np.arange(len(u)) * ts, u, y, "t,u,y")
    assert identify.main([str(csv), "-o", str(d / "auto.yaml")]) == 0
    assert identify.main([str(csv), "--model", "fopdt", "-o", str(d / "fopdt.yaml")]) == 0
    return d


def test_a_poor_fit_is_refused_naming_min_fit_and_force(two_mode_models, capsys):
    fopdt = yaml.safe_load((two_mode_models / "fopdt.yaml").read_text())["regions"][0]
    assert 90 < fopdt["quality"]["fit_percent"] < 95  # FOPDT misses the slow creep
    assert tune.main([str(two_mode_models / "fopdt.yaml"), *POSITIONAL, "--output-limits", "0", "4",
                      "--min-fit", "95"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert "not fit to tune" in err and "(< 95 %, --min-fit)" in err and "--force" in err


def test_identify_warnings_are_refused_and_force_goes_on_loudly(two_mode_models, capsys):
    models = two_mode_models / "auto.yaml"
    assert yaml.safe_load(models.read_text())["model"] == "parallel"
    assert tune.main([str(models), *POSITIONAL, "--output-limits", "0", "4"]) == 2
    err = capsys.readouterr().err
    assert "identify warned: FOPDT fits" in err and "--force" in err and err.count("\n") == 1
    status = tune.main([str(models), *POSITIONAL, "--output-limits", "0", "4", "--force"])
    captured = capsys.readouterr()
    assert status in (0, 1)
    assert "WARNING (--force): region I: identify warned: FOPDT fits" in captured.err
    # the design and the check ran on the structure identify chose, not on FOPDT
    assert "e^(-0.2s) (" in captured.out or "(4." in captured.out


def test_a_one_region_file_with_bounds_names_the_fix(tmp_path, capsys):
    path = tmp_path / "models.yaml"
    path.write_text(yaml.safe_dump({"region_bounds": [1.0, 2.0], "regions": [
        {"region": "III", "K": 0.7, "tau": 146.0, "theta": 19.0}]}))
    assert tune.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert "need 0 region bounds" in err and "--bounds" in err and err.count("\n") == 1
