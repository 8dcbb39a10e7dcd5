"""``play BAG``: a recorded run as a bench. The pacing and topic mapping without ROS; then a
real recorded run (the main job's bag, read with rosbags) played as ``/replay1`` and seen by
a console, in its own process, as a live bench marked replay."""

from __future__ import annotations

import json
import time
import urllib.request

import pytest

from pt326_driver.bag.playback import Playback, Recorded, bench_topics, read_run

from bench_processes import Proc, bench_env


def test_the_bench_is_found_under_whatever_namespace_it_was_recorded_in():
    ns, mapping = bench_topics({"/bench2/temperature": "sensor_msgs/msg/Temperature",
                                "/bench2/setpoint": "std_msgs/msg/Float64",
                                "/bench2/active_region": "std_msgs/msg/UInt8",
                                "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray"})
    assert ns == "/bench2" and mapping == {"/bench2/temperature": "temperature",
                                           "/bench2/setpoint": "setpoint",
                                           "/bench2/active_region": "active_region"}
    assert bench_topics({"/temperature": "sensor_msgs/msg/Temperature"}) == (
        "/", {"/temperature": "temperature"})
    with pytest.raises(ValueError, match="not a PT326 run"):
        bench_topics({"/chatter": "std_msgs/msg/String"})
    with pytest.raises(ValueError, match="several benches"):
        bench_topics({"/a/temperature": "sensor_msgs/msg/Temperature",
                      "/b/temperature": "sensor_msgs/msg/Temperature"})


def run(n=10, period_ns=100_000_000):
    return [Recorded(1_000_000_000 + k * period_ns, "temperature", bytes([k])) for k in range(n)]


def test_messages_are_due_on_the_recordings_clock_at_the_rate():
    p = Playback(run(), rate=2.0)
    assert [m.data for m in p.due(100.0)] == [bytes([0])]  # the first call starts the clock
    assert p.due(100.04) == []
    assert [m.data[0] for m in p.due(100.2)] == [1, 2, 3, 4]  # 0.1 s recorded = 0.05 s here
    assert [m.data[0] for m in p.due(200.0)] == [5, 6, 7, 8, 9]
    assert p.finished and p.due(300.0) == []
    with pytest.raises(ValueError, match="above 0"):
        Playback(run(), rate=0.0)


def test_with_loop_it_starts_again_one_sample_after_the_last():
    p = Playback(run(), rate=1.0, loop=True)
    p.due(0.0)
    assert [m.data[0] for m in p.due(0.95)] == list(range(1, 10))
    assert p.due(0.95) == [] and not p.finished
    assert [m.data[0] for m in p.due(1.0)] == [0]  # 0.9 s + one 0.1 s sample period
    assert p.rounds == 1 and p.position_s(1.05) == pytest.approx(0.05)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from pt326_control.experiment import run_closed_loop
    from pt326_control.setpoint_profile import SetpointProfile

    from conftest import PARAMS

    out = tmp_path_factory.mktemp("recorded")
    result = run_closed_loop(out / "run", SetpointProfile.from_steps([38.0], [20.0]),
                             params_file=PARAMS / "pt326.yaml")
    return result.bag


def test_a_recorded_run_is_read_with_its_topics(recorded):
    ns, messages = read_run(recorded)
    topics = {m.topic for m in messages}
    assert ns == "/" and {"temperature", "setpoint", "actuator_command",
                          "active_region"} <= topics
    assert sum(m.topic == "temperature" for m in messages) == pytest.approx(200, abs=3)


def test_a_replay_is_a_bench_marked_replay_on_the_console(recorded, tmp_path):
    env = {**bench_env(offset=23), "ROS_LOG_DIR": str(tmp_path / "log")}
    console = Proc("console", "--port", "0", "--runs-dir", str(tmp_path / "runs"), env=env)
    player = Proc("play", str(recorded), "--rate", "1", "--loop", "--ros-args", "-r",
                  "__ns:=/replay1", env=env)
    try:
        url = console.wait_for(lambda line: line.startswith("console: http"), 60).split()[1]
        deadline = time.monotonic() + 60
        while True:
            with urllib.request.urlopen(url + "api/fleet", timeout=10) as r:
                benches = {b["namespace"]: b for b in json.loads(r.read())["benches"]}
            b = benches.get("/replay1")
            if b and b["replay"] and b["state"] == "live" and b["temperature_degC"]:
                break
            assert time.monotonic() < deadline, (benches, player.output)
            time.sleep(0.2)
        assert 20.0 < b["temperature_degC"] < 45.0 and "replaying" in b["health"]
        assert b["host"] is None  # no driver: nobody claims a heater here
    finally:
        assert player.stop() == 0, player.output
        console.stop()


def test_without_loop_it_stops_by_itself_after_the_run(recorded, tmp_path):
    env = {**bench_env(offset=29), "ROS_LOG_DIR": str(tmp_path / "log")}
    player = Proc("play", str(recorded), "--rate", "20", env=env)  # 20 s of run in 1 s
    assert player.proc.wait(60) == 0, player.output
    assert "the run is over" in player.output and "Traceback" not in player.output


@pytest.mark.parametrize("args,words", [(["/nonexistent/bag"], "cannot read the bag"),
                                        (["BAG", "--rate", "0"], "--rate must be")])
def test_a_bad_bag_or_rate_is_one_error_line_and_exit_2(recorded, tmp_path, args, words):
    args = [str(recorded) if a == "BAG" else a for a in args]
    player = Proc("play", *args, env={**bench_env(offset=31),
                                      "ROS_LOG_DIR": str(tmp_path / "log")})
    assert player.proc.wait(60) == 2, player.output
    errors = [line for line in player.lines if line.startswith("error:")]
    assert len(errors) == 1 and words in errors[0], player.output


def test_it_never_plays_into_the_namespace_of_a_live_driver(recorded, tmp_path):
    env = {**bench_env(offset=37), "ROS_LOG_DIR": str(tmp_path / "log")}
    driver = Proc("driver", "--ros-args", "-r", "__ns:=/bench9", "-p", "lockstep:=false",
                  env=env)
    try:
        driver.wait_for(lambda line: "driver up" in line, 60)
        player = Proc("play", str(recorded), "--loop", "--ros-args", "-r", "__ns:=/bench9",
                      env=env)
        assert player.proc.wait(60) == 0, player.output
        assert "a driver runs in /bench9" in player.output
        assert "publishing" not in player.output  # not even a publisher was made there
    finally:
        driver.stop()
