"""A bench in a warm room: a first setpoint just above (or below) the room's ambient.

The family of issue 20 spans ambients 20-35 degC under the main job's 35 degC first setpoint,
so a unit at 34.7 degC starts with a 0.3 degC "step". Its 2 % band and 1 % overshoot are
inside the measurement noise, so it is held, not judged against the minimum-time bound; and a
room warmer than a setpoint cannot be served by a heater at all, which commission says before
anything heats.
"""

import csv
import json
from dataclasses import replace

import pytest

from pt326_control.minimum_time import (
    GOALS,
    SMALLEST_JUDGED_STEP,
    minimum_time_bound,
    minimum_time_step,
)
from pt326_control.setpoint_profile import paper_experiment
from pt326_identification.commissioning import commission
from pt326_identification.tuning.twin_tuner import step_score
from pt326_sim.plant import PlantParams
from pt326_sim.plant_file import write_plant_file


def warm(ambient: float) -> PlantParams:
    return replace(PlantParams(), ambient_temperature=ambient)


def test_a_step_smaller_than_the_noise_allows_is_held_not_judged():
    step, y = minimum_time_step({"ambient_temperature": 34.7}, None, 35.0)
    assert not step.judged
    assert step.bang_s == step.brake_s == 0.0 and 0.0 < step.hold_V < 0.2
    assert step.rise_time_s is step.settling_time_s is None
    assert y[-1] == pytest.approx(35.0, abs=0.05)  # the holding input holds it
    # just above the threshold, the bound is the usual bang(-brake)-hold search again
    big, _ = minimum_time_step({"ambient_temperature": 35.0 - SMALLEST_JUDGED_STEP - 0.1},
                               None, 35.0)
    assert big.judged and big.bang_V == 4.0 and big.bang_s > 0 and big.settling_time_s


def test_the_later_steps_of_a_warm_room_profile_are_judged_as_usual():
    bound = minimum_time_bound(warm(34.7), paper_experiment())
    assert [b.judged for b in bound] == [False, True, True, True, True]
    assert all(b.settling_time_s > 0 for b in bound[1:])


def test_an_unjudged_step_never_decides_a_score():
    row = {"judged": False, "rise_ratio": None, "settling_ratio": None,
           "overshoot_pct": None}
    assert step_score(row) == 0.0
    judged = {**row, "judged": True, "rise_ratio": 1.0, "settling_ratio": 1.0,
              "overshoot_pct": 0.5}
    assert step_score(judged) == pytest.approx(1.0 / GOALS["rise"])
    assert step_score({**judged, "settling_ratio": None}) == float("inf")


def test_commission_refuses_a_profile_below_the_room_before_it_heats(tmp_path, capsys):
    f = write_plant_file(tmp_path / "hot.yaml", warm(36.0))
    assert commission.main(["--output-dir", str(tmp_path / "c"), "--plant-file", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: the bench is at 36.0 degC at rest") and "--setpoints" in err
    assert len(err.splitlines()) == 1
    suggested = [float(v) for v in err.split("--setpoints ")[1].rstrip(")").split()]
    assert min(suggested) > 36.0
    rows = list(csv.reader((tmp_path / "c" / "experiment.csv").open()))[1:]
    assert rows and all(float(r[1]) == 0.0 for r in rows)  # nothing heated
    assert json.loads((tmp_path / "c" / "commission.json").read_text())["status"] == "refused"
