"""`report BAG`: the main job's own analysis, on any bag of a bench (namespaced or not, MCAP or
sqlite3); and the profile checks the main job makes before it heats anything."""

import json
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader

from pt326_control.bag_report import ReportError, bench_namespaces, choose_namespace
from pt326_control.experiment import main as experiment_main
from pt326_control.experiment import run_closed_loop
from pt326_control.profile_limits import (
    BenchLimits,
    bench_limits,
    profile_problems,
    start_warnings,
)
from pt326_control.report import main as report_main
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import TYPESTORE, BagWriter
from pt326_driver.ros.params_files import read_params_file

from conftest import PARAMS


@pytest.fixture(scope="module")
def main_job(tmp_path_factory):
    """The main job on a short profile (two regions), lock-step, with the repo's params."""
    out = tmp_path_factory.mktemp("main_job")
    profile = SetpointProfile.from_steps([35.0, 45.0], [30.0])
    return run_closed_loop(out, profile, params_file=PARAMS / "pt326.yaml")


def steps_of(metrics_file: Path) -> list[dict]:
    return json.loads(Path(metrics_file).read_text())["steps"]


def copy_bag(src: Path, dst: Path, storage: str, namespace: str) -> None:
    """The same messages (bytes and times) under ``namespace``, in another storage."""
    with AnyReader([src], default_typestore=TYPESTORE) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        rename = {t: t if t == "/diagnostics" else f"{namespace}{t}" for t in topics}
        writer = BagWriter(dst, {rename[t]: m for t, m in topics.items()}, storage)
        for conn, t, raw in reader.messages():
            writer.write(rename[conn.topic], t, raw)
        writer.close()


def test_report_on_the_main_jobs_bag_gives_exactly_its_metrics(main_job, tmp_path, capsys):
    assert report_main([str(main_job.bag), "-o", str(tmp_path / "r")]) == 0
    assert steps_of(tmp_path / "r" / "metrics.json") == steps_of(main_job.metrics_file)
    assert (tmp_path / "r" / "closed_loop.png").stat().st_size > 10_000
    assert [m["to_degC"] for m in steps_of(main_job.metrics_file)] == [35.0, 45.0]
    out = capsys.readouterr().out
    assert "35.0 ->  45.0" in out and "wrote: figure" in out


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_report_finds_a_bench_in_a_namespace_in_either_storage(main_job, tmp_path, storage):
    bag = tmp_path / "bench2_bag"
    copy_bag(main_job.bag, bag, storage, "/bench2")
    assert report_main([str(bag), "-o", str(tmp_path / "r")]) == 0
    assert steps_of(tmp_path / "r" / "metrics.json") == steps_of(main_job.metrics_file)
    assert json.loads((tmp_path / "r" / "metrics.json").read_text())["namespace"] == "/bench2"


def test_report_writes_beside_the_bag_by_default_and_never_overwrites(main_job, tmp_path,
                                                                      capsys):
    bag = tmp_path / "run" / "bag"
    copy_bag(main_job.bag, bag, "mcap", "")
    assert report_main([str(bag)]) == 0
    assert (tmp_path / "run" / "metrics.json").is_file()
    capsys.readouterr()
    assert report_main([str(bag)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "exists" in err and len(err.splitlines()) == 1


def test_report_refuses_what_is_not_a_bench_bag_in_one_line(tmp_path, capsys):
    assert report_main([str(tmp_path / "nothing")]) == 2
    assert capsys.readouterr().err.startswith("error: no bag at")
    (tmp_path / "empty").mkdir()
    assert report_main([str(tmp_path / "empty"), "-o", str(tmp_path / "o1")]) == 2
    assert "not a readable rosbag2 bag" in capsys.readouterr().err
    lonely = tmp_path / "lonely"
    BagWriter(lonely, {"/voltage": "std_msgs/msg/Float64"}).close()
    assert report_main([str(lonely), "-o", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert "no bench" in err and "/voltage" in err and "Traceback" not in err


def test_several_benches_need_a_namespace():
    topics = {"/a/temperature", "/a/setpoint", "/b/temperature", "/b/setpoint", "/diagnostics",
              "/c/temperature"}
    assert bench_namespaces(topics) == ["/a", "/b"]
    with pytest.raises(ReportError, match="--namespace"):
        choose_namespace(topics)
    assert choose_namespace(topics, "b") == "/b" and choose_namespace(topics, "/a/") == "/a"
    with pytest.raises(ReportError, match="/c"):
        choose_namespace(topics, "/c")
    assert choose_namespace({"/temperature", "/setpoint"}) == ""


# ---- the limits a profile must stay within ---------------------------------------------------
def test_the_bench_limits_come_from_the_params_file_for_that_namespace():
    data = read_params_file(PARAMS / "pt326.yaml")
    limits = bench_limits(data, "/bench2")
    assert limits == BenchLimits(75.0, 5.0, (25.0, 70.0), 29.6)
    assert limits.highest_setpoint == 70.0
    data["/**/driver"]["ros__parameters"]["trip_temperature"] = 60.0
    assert bench_limits(data, "/bench2", simulated=False).highest_setpoint == 55.0
    assert bench_limits(data, "", simulated=False).ambient is None
    assert bench_limits(None, plant={"ambient_temperature": 20.0}).ambient == 20.0


def test_profiles_leaving_the_trip_limits_or_below_ambient_are_refused_with_the_reason():
    limits = BenchLimits(75.0, 5.0, (25.0, 72.0), 29.6)
    ok = SetpointProfile.from_steps([35.0, 70.0, 30.0], [10.0])
    assert profile_problems(ok, limits) == []
    hot = profile_problems(SetpointProfile.from_steps([35.0, 71.0], [10.0]), limits)
    assert len(hot) == 1 and "trip_temperature 75 minus trip_reset_margin 5" in hot[0]
    cold = profile_problems(SetpointProfile.from_steps([29.0], [10.0]), limits)
    assert len(cold) == 1 and "ambient temperature 29.6" in cold[0]
    outside = profile_problems(SetpointProfile.from_steps([24.0], [10.0]),
                               BenchLimits(75.0, 5.0, (25.0, 70.0), None))
    assert len(outside) == 1 and "setpoint_limits 25..70" in outside[0]
    # a real bench: no ambient known, a warning once the start temperature is in
    assert profile_problems(SetpointProfile.from_steps([27.0], [10.0]),
                            BenchLimits(75.0, 5.0, (25.0, 70.0), None)) == []
    assert start_warnings(SetpointProfile.from_steps([27.0, 35.0], [10.0]), 28.0)
    assert start_warnings(SetpointProfile.from_steps([35.0], [10.0]), 28.0) == []


@pytest.mark.parametrize("argv, message", [
    (["--setpoints", "35", "72"], "above 70 degC"),
    (["--setpoints", "29"], "below the simulated bench's ambient"),
    (["--backend", "usb1208fs", "--seed", "3"], "--seed is for the simulated bench only"),
])
def test_the_experiment_refuses_before_heating_anything(argv, message, tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*argv, "--params-file", str(PARAMS / "pt326.yaml"), "--output-dir", str(out)]
    assert experiment_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and message in err and len(err.splitlines()) == 1
    assert not out.exists()
