"""Plant files (the digital twin's format) and the units to test on: read, write, refuse; the
simulated bench (backend, driver node, closed_loop_experiment, step_test) loads them."""

import math
from dataclasses import replace

import numpy as np
import pytest

from pt326_control import experiment
from pt326_driver.bench.backends.simulated import PARAMETERS as SIM_PARAMETERS
from pt326_driver.bench.backends.simulated import backend_from_parameters
from pt326_identification.identification import step_test
from pt326_sim.plant import PlantParams, PT326Plant
from pt326_sim.plant_file import (
    PlantFileError,
    plant_params_from_mapping,
    read_plant_file,
    write_plant_file,
)
from pt326_sim.units import (
    AMBIENT_RANGE,
    NAMED_UNITS,
    REACH_TEMPERATURE,
    SENSOR_LAG_RANGE,
    THROTTLE_RANGE,
    highest_temperature,
    named_unit,
    unit_family,
)


# ---- the format ------------------------------------------------------------------------------
def test_an_empty_file_is_the_default_plant(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("{}\n")
    assert read_plant_file(f) == PlantParams()
    f.write_text("")  # an empty YAML document: no key changed
    assert read_plant_file(f) == PlantParams()


def test_keys_left_out_keep_their_defaults(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("ambient_temperature: 22\nsensor_position: 2\nthrottle_deg: 30.0\n"
                 "rise_points: [[0, 0], [2, 20], [4, 40]]\n")
    p = read_plant_file(f)
    assert p == replace(PlantParams(), ambient_temperature=22.0, sensor_position=2,
                        throttle_deg=30.0, rise_points=((0.0, 0.0), (2.0, 20.0), (4.0, 40.0)))
    assert PT326Plant(p).steady_state_temperature(2.0) == pytest.approx(
        22.0 + 20.0 * 0.93 * (30 / 40) ** -0.5)


@pytest.mark.parametrize("unit", unit_family(5, seed=11) + [u.params for u in NAMED_UNITS])
def test_write_then_read_gives_the_same_plant(tmp_path, unit):
    f = write_plant_file(tmp_path / "unit.yaml", unit, header="a unit\nof the family")
    assert f.read_text().startswith("# a unit\n# of the family\n")
    back = read_plant_file(f)
    a, b = PT326Plant(unit, seed=1), PT326Plant(back, seed=1)
    for u in (0.0, 0.7, 1.5, 2.5, 4.0):
        assert b.steady_state_temperature(u) == pytest.approx(a.steady_state_temperature(u),
                                                              rel=1e-9)
        assert b.time_constant(u) == pytest.approx(a.time_constant(u), rel=1e-9)
    assert back.sensor_position == unit.sensor_position
    assert back.sensor_lag == pytest.approx(unit.sensor_lag, rel=1e-9)


def test_only_changed_writes_the_difference(tmp_path):
    unit = named_unit("third").params
    f = write_plant_file(tmp_path / "third.yaml", unit, only_changed=True)
    import yaml
    assert yaml.safe_load(f.read_text()) == named_unit("third").overrides
    assert read_plant_file(f) == unit
    assert read_plant_file(write_plant_file(tmp_path / "d.yaml", PlantParams(),
                                            only_changed=True)) == PlantParams()


@pytest.mark.parametrize("text, key, why", [
    ("heater_gain: 2.0", "heater_gain", "unknown key"),
    ("sensor_lag: fast", "sensor_lag", "must be a number"),
    ("sensor_lag: true", "sensor_lag", "must be a number"),
    ("sensor_lag: .nan", "sensor_lag", "finite"),
    ("ambient_temperature: .inf", "ambient_temperature", "finite"),
    ("sensor_lag: 0", "sensor_lag", "> 0"),
    ("throttle_deg: 95", "throttle_deg", "<= 90"),
    ("sensor_position: 4", "sensor_position", "1..3"),
    ("sensor_position: 2.0", "sensor_position", "integer"),
    ("quantize: 1", "quantize", "true or false"),
    ("position_delay: [0.1, 0.2]", "position_delay", "3 numbers"),
    ("position_gain: [1.0, 0.9, 0]", "position_gain", "> 0"),
    ("rise_points: [[0, 0], [1, 10], [1, 12]]", "rise_points", "strictly increase"),
    ("rise_points: [[0, 0], [1, -1]]", "rise_points", ">= 0"),
    ("rise_points: [[0, 0], [1, 10], [2, 5]]", "rise_points", "must not decrease"),
    ("time_constant_points: [[0, 0], [1, 6]]", "time_constant_points", "> 0"),
    ("time_constant_points: [[0, 5]]", "time_constant_points", "at least 2"),
    ("time_constant_points: [[0, 5, 1], [1, 6]]", "time_constant_points", "pair"),
    ("stuck_input: 9", "stuck_input", "<= 4.095"),
    ("noise_base: -0.1", "noise_base", ">= 0"),
    ("calibration: 38.2", "calibration", "list of numbers"),
])
def test_a_bad_key_is_refused_in_one_line_naming_it(tmp_path, text, key, why):
    f = tmp_path / "bad.yaml"
    f.write_text(text + "\n")
    with pytest.raises(PlantFileError) as err:
        read_plant_file(f)
    msg = str(err.value)
    assert "\n" not in msg and msg.startswith(f"{f}: ")
    assert why in msg, msg
    if why != "must not decrease":  # found by PlantParams on the whole set
        assert key in msg, msg


@pytest.mark.parametrize("text, why", [("- 1\n- 2\n", "mapping"), ("a: [1\n", "not valid YAML")])
def test_a_file_that_is_no_mapping_is_refused(tmp_path, text, why):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(PlantFileError, match=why):
        read_plant_file(f)


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(PlantFileError, match="no such plant file"):
        read_plant_file(tmp_path / "nope.yaml")
    with pytest.raises(PlantFileError, match="directory"):
        read_plant_file(tmp_path)


def test_a_mapping_changes_a_base():
    base = named_unit("mismatched").params
    p = plant_params_from_mapping({"sensor_lag": 0.5}, base)
    assert (p.sensor_position, p.throttle_deg, p.sensor_lag) == (3, 60.0, 0.5)


# ---- the simulated bench loads it --------------------------------------------------------------
def _backend(**values):
    return backend_from_parameters(SIM_PARAMETERS.check(values))


def test_the_simulated_backend_loads_a_plant_file(tmp_path):
    unit = unit_family(1, seed=3)[0]
    f = write_plant_file(tmp_path / "unit.yaml", unit)
    plant = _backend(plant_file=str(f)).plant
    assert plant.params == read_plant_file(f)
    assert plant.temperature == pytest.approx(unit.ambient_temperature)
    # parameters that spell out the defaults do not undo the file ...
    same = _backend(plant_file=str(f), sensor_position=1, throttle_deg=40.0,
                    ambient_temperature=29.6).plant
    assert same.params == plant.params
    # ... others change the unit, and noise off silences it
    moved = _backend(plant_file=str(f), sensor_position=3 if unit.sensor_position != 3 else 2,
                     throttle_deg=55.0, noise=False).plant
    assert moved.params.throttle_deg == 55.0 and moved.params.noise_base == 0.0
    assert moved.params.rise_points == plant.params.rise_points


def test_a_bad_plant_file_stops_the_backend_with_the_key(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("sensor_lag: -1\n")
    with pytest.raises(ValueError, match=r"sim.plant_file .*bad.yaml: sensor_lag: must be > 0"):
        _backend(plant_file=str(f))


def test_the_driver_node_simulates_the_plant_file(tmp_path):
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph
    unit = named_unit("third").params
    f = write_plant_file(tmp_path / "third.yaml", unit)
    with InProcessGraph() as g:
        driver = g.add(DriverNode, use_sim_time=False,
                       parameters={"lockstep": True, "autostart": False,
                                   "sim.plant_file": str(f)})
        assert driver.loop.backend.plant.params == unit


def test_closed_loop_experiment_refuses_a_bad_plant_file(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text("throttle_deg: 5\n")
    assert experiment.main(["--plant-file", str(f), "--output-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --plant-file ") and "throttle_deg: must be >= 20" in err
    assert len(err.splitlines()) == 1 and not (tmp_path / "r").exists()


def test_closed_loop_experiment_takes_the_ambient_of_the_plant_file(tmp_path, capsys):
    f = write_plant_file(tmp_path / "warm.yaml", replace(PlantParams(), ambient_temperature=37.0))
    code = experiment.main(["--plant-file", str(f), "--setpoints", "35", "45",
                            "--output-dir", str(tmp_path / "r")])
    assert code == 2
    assert "below the simulated bench's ambient temperature 37 degC" in capsys.readouterr().err


def test_step_test_refuses_a_bad_plant_file(tmp_path, capsys):
    f = tmp_path / "bad.yaml"
    f.write_text("unknown: 1\n")
    assert step_test.main(["--plant-file", str(f), "--output-dir", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --plant-file ") and "unknown: unknown key" in err


def test_step_test_runs_on_the_plant_file(tmp_path):
    from pt326_driver.bag.bag_io import read_messages, scalar_series
    unit = replace(named_unit("third").params, noise_base=0.0, noise_per_degree=0.0)
    f = write_plant_file(tmp_path / "third.yaml", unit)
    out = tmp_path / "s"
    assert step_test.main(["--plant-file", str(f), "--levels", "0", "2", "--durations", "1",
                           "40", "--output-dir", str(out)]) == 0
    y = scalar_series(read_messages(out / "bag"), "/temperature").y
    def last(params):  # the same staircase on the plant itself
        plant = PT326Plant(params)
        for k in range(len(y)):
            plant.set_input(0.0 if k < 10 else 2.0)
            plant.step(0.1)
        return plant.temperature
    assert y[0] == pytest.approx(22.0, abs=0.05)
    assert y[-1] == pytest.approx(last(unit), abs=0.05)  # the third plant's ...
    assert abs(y[-1] - last(PlantParams())) > 3  # ... not the default's


# ---- the units ---------------------------------------------------------------------------------
def test_the_family_is_seeded_and_within_issue_20s_ranges():
    family = unit_family(40, seed=5)
    assert family == unit_family(40, seed=5) and family != unit_family(40, seed=6)
    d = PlantParams()
    for u in family:
        assert AMBIENT_RANGE[0] <= u.ambient_temperature <= AMBIENT_RANGE[1]
        assert SENSOR_LAG_RANGE[0] <= u.sensor_lag <= SENSOR_LAG_RANGE[1]
        assert THROTTLE_RANGE[0] <= u.throttle_deg <= THROTTLE_RANGE[1]
        rise = np.array([v for _, v in u.rise_points[1:]]) / [v for _, v in d.rise_points[1:]]
        tau = np.array([v for _, v in u.time_constant_points]) / [
            v for _, v in d.time_constant_points]
        assert np.all((0.85 - 1e-12 <= rise) & (rise <= 1.2 + 1e-12)), rise
        assert np.all((0.7 - 1e-12 <= tau) & (tau <= 1.4 + 1e-12)), tau
        assert highest_temperature(u) >= REACH_TEMPERATURE
    # it spans the ranges: every hole, and most of each interval
    assert {u.sensor_position for u in family} == {1, 2, 3}
    ambient = [u.ambient_temperature for u in family]
    assert min(ambient) < 23 and max(ambient) > 32


def test_the_named_units_are_the_benchmarks_plants():
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    from minimum_time_bound import PLANTS
    assert list(PLANTS.values()) == [u.overrides for u in NAMED_UNITS]
    assert named_unit("mismatched").params.transport_delay == pytest.approx(0.22 / 1.5)
    with pytest.raises(ValueError, match="no named unit"):
        named_unit("fourth")
    assert not math.isnan(highest_temperature(named_unit("third").params))
