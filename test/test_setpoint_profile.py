"""Setpoint schedules from parameters and files."""

import pytest

from pt326_control.setpoint_profile import ProfileError, SetpointProfile, paper_experiment


def test_steps_from_values_and_one_duration():
    p = SetpointProfile.from_steps([35, 45, 55], [100])
    assert p.times == (0.0, 100.0, 200.0) and p.end == 300.0
    assert [p.value_at(t) for t in (0, 99.9, 100, 250, 1e6)] == [35, 35, 45, 55, 55]


def test_paper_experiment_visits_all_regions_and_comes_back():
    p = paper_experiment()
    assert p.values == (35.0, 45.0, 55.0, 45.0, 35.0)


def test_csv_and_yaml_files(tmp_path):
    csv = tmp_path / "p.csv"
    csv.write_text("time_s,setpoint_degC\n0,40\n50,50\n")
    p = SetpointProfile.from_file(csv)
    assert p.values == (40.0, 50.0) and p.end == 100.0
    yml = tmp_path / "p.yaml"
    yml.write_text("steps:\n  - {time_s: 0, setpoint_degC: 38}\n"
                   "  - {time_s: 30, setpoint_degC: 48}\n"
                   "end_s: 90\n")
    p = SetpointProfile.from_file(yml)
    assert p.value_at(45) == 48.0 and p.end == 90.0


@pytest.mark.parametrize("setpoints,durations", [([35, 45], [10, 20, 30]), ([35], [0]),
                                                 ([float("nan")], [10]), ([], [10])])
def test_bad_steps_are_refused(setpoints, durations):
    with pytest.raises(ProfileError):
        SetpointProfile.from_steps(setpoints, durations)


def test_bad_files_are_refused(tmp_path):
    with pytest.raises(ProfileError, match="cannot read"):
        SetpointProfile.from_file(tmp_path / "missing.csv")
    bad = tmp_path / "bad.yaml"
    bad.write_text("steps: 3\n")
    with pytest.raises(ProfileError, match="not a setpoint profile"):
        SetpointProfile.from_file(bad)
    unordered = tmp_path / "u.csv"
    unordered.write_text("time_s,setpoint_degC\n0,40\n50,50\n20,45\n")
    with pytest.raises(ProfileError, match="increase"):
        SetpointProfile.from_file(unordered)
