"""The instructor's actions and the lab's roles, as plain Python (issue 21): which benches a
control names, a group's profile checked against each bench's limits, the schedule the
console follows, who may steer what, and a recording's CSV."""

import pytest

from pt326_control.console.access import AccessPolicy, read_students
from pt326_control.console.controls import ControlError
from pt326_control.console.instructor import (
    ProfileRun,
    bench_limits_of,
    group_problems,
    parse_profile,
    selected_benches,
)
from pt326_control.console.run_export import columns, write_csv
from pt326_control.profile_limits import BenchLimits

BENCHES = ["/bench1", "/bench2", "/bench3"]


def test_a_control_names_one_bench_a_group_or_all():
    assert selected_benches({"bench": "/bench2"}, BENCHES) == ["/bench2"]
    assert selected_benches({"benches": ["/bench3", "/bench1", "/bench3"]}, BENCHES) == [
        "/bench1", "/bench3"]
    assert selected_benches({"benches": "all"}, BENCHES) == BENCHES


@pytest.mark.parametrize("body,words", [
    ({"bench": "/bench9"}, "unknown bench '/bench9'; benches: ['/bench1', '/bench2', "
                           "'/bench3']"),
    ({"benches": ["/bench1", "/x"]}, "unknown bench '/x'"),
    ({"benches": []}, "give 'bench'"),
    ({"benches": "some"}, "give 'bench'"),
    ({}, "give 'bench'"),
    ({"bench": "/bench1", "benches": "all"}, "not both"),
    ([], "must be a JSON object"),
])
def test_a_bad_selection_is_refused_with_the_reason(body, words):
    with pytest.raises(ControlError) as err:
        selected_benches(body, BENCHES)
    assert words in str(err.value)


def test_all_with_no_bench_found_is_refused():
    with pytest.raises(ControlError, match="none yet"):
        selected_benches({"benches": "all"}, [])


def test_a_profile_as_setpoint_profile_takes_it():
    p = parse_profile({"steps": [{"time_s": 0, "setpoint_degC": 35},
                                 {"time_s": 60, "setpoint_degC": 45.5}], "end_s": 120})
    assert (p.times, p.values, p.end) == ((0.0, 60.0), (35.0, 45.5), 120.0)


@pytest.mark.parametrize("body,words", [
    ({}, "give 'steps'"),
    ({"steps": [{"time_s": 0}], "end_s": 10}, "each step needs time_s and setpoint_degC"),
    ({"steps": [{"time_s": 0, "setpoint_degC": "hot"}], "end_s": 10}, "each step needs"),
    ({"steps": [{"time_s": 5, "setpoint_degC": 40}], "end_s": 10}, "must start at 0 s"),
    ({"steps": [{"time_s": 0, "setpoint_degC": 40}], "end_s": 0}, "the end must follow"),
    ({"steps": [{"time_s": 0, "setpoint_degC": 40}], "end_s": True}, "each step needs"),
    ({"steps": [{"time_s": i, "setpoint_degC": 40} for i in range(65)], "end_s": 99},
     "at most 64 steps"),
])
def test_a_bad_profile_is_refused_with_the_reason(body, words):
    with pytest.raises(ControlError) as err:
        parse_profile(body)
    assert words in str(err.value)


def test_each_bench_s_limits_judge_the_group_s_profile():
    paper = BenchLimits(75.0, 5.0, (25.0, 70.0))
    cooler = bench_limits_of((25.0, 70.0), {"trip_temperature_degC": "60",
                                            "trip_reset_margin_degC": "5"})
    assert cooler == BenchLimits(60.0, 5.0, (25.0, 70.0))
    narrow = bench_limits_of((30.0, 50.0), {"trip_temperature_degC": "75",
                                            "trip_reset_margin_degC": "5"})
    p = parse_profile({"steps": [{"time_s": 0, "setpoint_degC": 35},
                                 {"time_s": 60, "setpoint_degC": 58}], "end_s": 120})
    problems = group_problems(p, {"/bench1": paper, "/bench2": cooler, "/bench3": narrow,
                                  "/bench4": None})
    assert set(problems) == {"/bench2", "/bench3", "/bench4"}  # bench1 can run it
    assert problems["/bench2"] == [
        "setpoint 58 degC is above 55 degC, the driver's trip_temperature 60 minus "
        "trip_reset_margin 5: an overshoot would trip the heater off, and the trip could "
        "not be reset so close to the limit"]
    assert problems["/bench3"] == [
        "setpoint 58 degC is outside the controller's setpoint_limits 30..50 degC: it would "
        "be refused and the previous one kept"]
    assert "not known yet" in problems["/bench4"][0]
    assert bench_limits_of(None, {"trip_temperature_degC": "75",
                                  "trip_reset_margin_degC": "5"}) is None
    assert bench_limits_of((25.0, 70.0), {}) is None


def test_a_profile_run_publishes_each_step_once_when_it_is_due():
    p = parse_profile({"steps": [{"time_s": 0, "setpoint_degC": 35},
                                 {"time_s": 10, "setpoint_degC": 45}], "end_s": 20})
    run = ProfileRun(p, started_at=100.0)
    assert run.due(100.0) == 35.0
    assert run.due(105.0) is None  # the same step: said once
    assert run.due(110.0) == 45.0 and run.due(119.0) is None
    assert not run.done(119.9) and run.done(120.0)
    assert run.describe(115.0) == {"step": 2, "steps": 2, "elapsed_s": 15.0, "end_s": 20.0}
    late = ProfileRun(p, started_at=0.0)
    assert late.due(15.0) == 45.0  # a late look gives the step in force, not the missed one


def test_students_file_lines():
    text = "# the lab\n/bench1 tok-anna-123\nbench2  tok-ben-4567  # Ben\n\n"
    assert read_students(text) == {"tok-anna-123": "/bench1", "tok-ben-4567": "/bench2"}
    for bad, words in [("/bench1", "line 1: give NAMESPACE TOKEN"),
                       ("/bench1 short", "line 1: a console token needs at least 8"),
                       ("/b1 same-token-1\n/b2 same-token-1", "line 2: this token is also "
                                                              "/b1's")]:
        with pytest.raises(ValueError) as err:
            read_students(bad, "s.txt")
        assert str(err.value).startswith("s.txt ") and words in str(err.value)


def test_who_steers_what():
    policy = AccessPolicy("0.0.0.0", "instructor-token",
                          {"anna-token-1": "/bench1", "ben-token-22": "/bench2"})
    teacher = policy.role("Bearer instructor-token")
    anna = policy.role("Bearer anna-token-1")
    assert policy.role(None) is None and policy.role("Bearer nobody-token") is None
    assert policy.role("instructor-token") is None  # not a bearer header
    assert teacher.refusal(BENCHES) is None
    assert anna.refusal(["/bench1"]) is None
    assert anna.refusal(BENCHES) == ("a student's token steers only /bench1; not /bench2, "
                                     "/bench3 (the instructor's token steers every bench)")
    assert policy.role("Bearer ben-token-22").refusal(["/bench1"]).startswith(
        "a student's token steers only /bench2; not /bench1")
    local = AccessPolicy("127.0.0.1", None, {"anna-token-1": "/bench1"})
    assert local.role(None).kind == "instructor"  # loopback: this machine's users, as before
    with pytest.raises(ValueError, match="also /bench1's"):
        AccessPolicy("0.0.0.0", "anna-token-1", {"anna-token-1": "/bench1"})


def test_the_csv_holds_each_topic_s_last_value_at_each_sample():
    samples = {"temperature": ([0.0, 0.1, 0.2, 0.3], [30.0, 30.5, 31.0, 31.5]),
               "setpoint": ([0.05], [40.0]),
               "actuator_command": ([0.0, 0.1, 0.2, 0.3], [1.0, 1.5, 2.0, 2.5]),
               "active_region": ([], [])}
    header, rows = columns(samples, "temperature")
    assert header == ["time_s", "temperature", "setpoint", "actuator_command", "active_region"]
    assert rows == [[0.0, 30.0, None, 1.0, None], [0.1, 30.5, 40.0, 1.5, None],
                    [0.2, 31.0, 40.0, 2.0, None], [0.3, 31.5, 40.0, 2.5, None]]
    assert write_csv(header, rows[:2]).splitlines() == [
        "time_s,temperature,setpoint,actuator_command,active_region",
        "0,30,,1,", "0.1,30.5,40,1.5,"]


def test_the_mcap_download_is_the_one_file_or_the_bag_zipped(tmp_path):
    import io
    import zipfile

    from pt326_control.console.run_export import mcap_download

    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (bag / "bag_0.mcap").write_bytes(b"\x89MCAP0\r\n")
    assert mcap_download(bag) == ("bag_0.mcap", bag / "bag_0.mcap")
    (bag / "bag_1.mcap").write_bytes(b"\x89MCAP0\r\n")  # a split bag: all of it, zipped
    name, data = mcap_download(bag)
    assert name == "bag.zip"
    assert sorted(zipfile.ZipFile(io.BytesIO(data)).namelist()) == [
        "bag/bag_0.mcap", "bag/bag_1.mcap", "bag/metadata.yaml"]
