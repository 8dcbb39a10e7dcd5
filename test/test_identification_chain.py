"""The whole chain on the simulated bench, through the ROS 2 graph: experiment -> identify ->
tune -> the closed loop with the new gains.

* Position 1 (the paper's bench): the staircase 0 -> 1 -> 2 -> 3 V (60 s each) identifies
  eq. (2) within 10 %; the tuned loop meets the paper's specification in all three regions.
* Position 3 with the throttle at 20 deg (less air: more dead time, more gain, slower): the
  identified dead time and gains change, and the loop tuned for that bench (to a rise time
  below 6 s: the paper's 4 s is at the edge of what this bench can do) settles without
  oscillation in every region.
* A bag recorded in sqlite3 storage reads back and identifies too.

The closed-loop check is fair to a small-signal specification: in each region one setpoint
step from 35 % to 65 % of the temperature span the region was identified over, so the input
that holds either end lies inside the region and its PI law is the one judged, and each step
starts from rest (60 s after the previous, region-crossing step). A larger step would measure
the heater's power (the actuator saturates for most of the rise), not the tuning.
"""

import numpy as np
import pytest
import yaml
from scipy.ndimage import uniform_filter1d

from pt326_control.experiment import run_closed_loop
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import read_messages, scalar_series
from pt326_identification.identification import identify, step_test
from pt326_identification.tuning import tune

EQ2 = {"I": (9.5, 6.5), "II": (8.0, 15.0), "III": (10.0, 16.0)}  # region: K degC/V, tau s
CHECK_HOLD_S, APPROACH_HOLD_S = 40.0, 60.0


def experiment(tmp, name, *options):
    out = tmp / name
    assert step_test.main(["--output-dir", str(out), *options]) == 0
    models = out / "models.yaml"
    assert identify.main([str(out / "bag"), "-o", str(models), "--figures",
                          str(out / "figures")]) == 0
    return out, models, {r["region"]: r for r in yaml.safe_load(models.read_text())["regions"]}


def closed_loop(tmp, models_file, gains_file, plant=None):
    """One step per region inside it (see the module text); returns the checked steps."""
    models = tune.load_models(models_file).regions
    setpoints = [v for r in models for v in r.check_step()]
    durations = [CHECK_HOLD_S if i in (0, 1) or i % 2 else APPROACH_HOLD_S
                 for i in range(len(setpoints))]
    profile = SetpointProfile.from_steps(setpoints, durations)
    result = run_closed_loop(tmp, profile, params_file=gains_file, plant=plant)
    steps = result.metrics
    assert [round(m.to_degC, 6) for m in steps] == [round(v, 6) for v in setpoints]
    return {r.name: steps[2 * i + 1] for i, r in enumerate(models)}, result


def swings(bag, step) -> int:
    """How often the response crosses from one side of the setpoint to the other, outside a
    2 % band (1 s moving average against noise): 0 = no overshoot, 1 = one overshoot that
    decays, 2 or more = it oscillates."""
    msgs = read_messages(bag)
    temp = scalar_series(msgs, "/temperature")
    held = (temp.t >= step.start_s) & (temp.t < step.start_s + CHECK_HOLD_S)
    error = (uniform_filter1d(temp.y[held], 10, mode="nearest") - step.to_degC) / (
        step.to_degC - step.from_degC)
    side = np.sign(error[np.abs(error) > 0.02])
    return int(np.sum(side[1:] != side[:-1]))


@pytest.fixture(scope="module")
def position1(tmp_path_factory):
    return experiment(tmp_path_factory.mktemp("position1"), "step_test")


@pytest.fixture(scope="module")
def position3(tmp_path_factory):
    return experiment(tmp_path_factory.mktemp("position3"), "step_test", "--sensor-position",
                      "3", "--throttle", "20", "--durations", "80")


@pytest.mark.parametrize("region", ["I", "II", "III"])
def test_the_experiment_identifies_eq2_within_10_percent(position1, region):
    _, _, models = position1
    m, (k, tau) = models[region], EQ2[region]
    assert abs(m["K"] - k) / k < 0.10, m
    assert abs(m["tau"] - tau) / tau < 0.10, m
    assert abs(m["first_order"]["tau"] - tau) / tau < 0.10, m
    assert m["fit_percent"] > 95.0


def test_the_experiment_bag_and_the_identification_files(position1):
    out, _, models = position1
    msgs = read_messages(out / "bag")
    assert {"/voltage", "/temperature", "/actuator_command", "/applied_command"} <= set(msgs)
    assert len(msgs["/temperature"]) == len(msgs["/actuator_command"]) == 2401  # 240 s, 0.1 s
    assert [s["to"] for r in models.values() for s in r["steps"]] == [1.0, 2.0, 3.0]
    assert [r["input_range"] for r in models.values()] == [[0.0, 1.0], [1.0, 2.0], [2.0, 3.0]]
    assert models["I"]["output_range"][0] == pytest.approx(29.6, abs=0.2)  # paper: 29.6 degC
    for name in ("I", "II", "III"):
        assert (out / "figures" / f"region_{name}.png").stat().st_size > 10_000


def test_tuned_gains_meet_the_specification_in_the_closed_loop(position1, tmp_path):
    _, models_file, _ = position1
    gains = tmp_path / "switching_pi.yaml"
    assert tune.main([str(models_file), "-o", str(gains)]) == 0
    checked, result = closed_loop(tmp_path / "run", models_file, gains)
    for region, m in checked.items():
        assert m.rise_time_s is not None and m.rise_time_s < 4.0, (region, m)
        assert m.overshoot_pct is not None and m.overshoot_pct < 10.0, (region, m)
        assert swings(result.bag, m) <= 1, (region, m)


def test_the_chain_adapts_to_sensor_position_3_and_less_air(
        position1, position3, tmp_path, capsys):
    _, _, near = position1
    _, models_file, far = position3
    for region in ("I", "II", "III"):
        # 279 mm from the heater, at half the air flow: the air takes longer to get there ...
        assert far[region]["theta"] > near[region]["theta"] + 0.2, (near[region], far[region])
        # ... and less air carries the heat away: more gain, slower
        assert far[region]["K"] > 1.1 * near[region]["K"]
        assert far[region]["tau"] > 1.2 * near[region]["tau"]

    # This bench is at the edge of the paper's specification (the dead time limits region I's
    # gain, the heater's power region III's rise), so whether rise < 4 s is met is decided by
    # tenths of a percent; the question here is whether the chain adapts: tune to rise < 6 s.
    gains = tmp_path / "switching_pi.yaml"
    assert tune.main([str(models_file), "--sensor-position", "3", "--throttle", "20",
                      "--rise-time", "6", "-o", str(gains)]) == 0
    assert "specification met in every region" in capsys.readouterr().out
    checked, result = closed_loop(tmp_path / "run", models_file, gains,
                                  plant={"sensor_position": 3, "throttle_deg": 20.0})
    for region, m in checked.items():
        assert m.settling_time_s is not None, (region, m)  # settles within the step ...
        assert abs(m.steady_state_error_degC) < 0.1, (region, m)
        assert swings(result.bag, m) <= 1, (region, m)  # ... without oscillating


def test_a_sqlite3_bag_reads_and_identifies(tmp_path):
    out = tmp_path / "sqlite"
    assert step_test.main(["--output-dir", str(out), "--storage", "sqlite3", "--levels", "0",
                           "1", "--durations", "10", "40"]) == 0
    assert list((out / "bag").glob("*.db3")) and not list((out / "bag").glob("*.mcap"))
    assert "sqlite3" in (out / "bag" / "metadata.yaml").read_text()
    models = tmp_path / "models.yaml"
    assert identify.main([str(out / "bag"), "-o", str(models)]) == 0
    (region,) = yaml.safe_load(models.read_text())["regions"]
    assert region["region"] == "I"
    assert abs(region["K"] - 9.5) / 9.5 < 0.10 and abs(region["tau"] - 6.5) / 6.5 < 0.10
