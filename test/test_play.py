"""``play BAG``: a recorded run published again, through rclpy, as a bench marked replay.

A short main-job run is recorded (lock-step, root namespace), then played back under
``/replay1`` into the project's own recorder and a probe node, in an in-process graph; the
probe receives the recorded temperatures in order, at the recorded spacing over the rate, and
the recorder's bag of the replay reports the same figure data as the original. A loop is a
restart: the stamps and ``/clock`` go back (rclpy's time source gives a node on sim time the
jump back). play refuses a namespace with a live bench, and bad input is one ``error:`` line.
"""

import os
import random
import signal
import socket
import subprocess
import time
from dataclasses import replace

import numpy as np
import pytest
from rclpy.clock import JumpThreshold
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import Temperature
from std_msgs.msg import String
from test_report import copy_bag, steps_of

from pt326_control.bag_report import load_run
from pt326_control.experiment import run_closed_loop
from pt326_control.report import main as report_main
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.bag.bag_io import TYPESTORE, BagWriter, read_messages
from pt326_driver.bag.play import PlayNode
from pt326_driver.bag.play import main as play_main
from pt326_driver.bag.recorder_node import BagRecorderNode
from pt326_driver.bench.calibration_node import CalibrationNode
from pt326_driver.ros import topics
from pt326_driver.ros.in_process_graph import InProcessGraph, wait_for_subscribers
from pt326_driver.ros.node_tools import qos_profile, subscription

from conftest import PARAMS, REPO

RATE = 4.0


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The main job on a short profile (two regions, 16 s), with the repo's params."""
    out = tmp_path_factory.mktemp("play_run")
    profile = SetpointProfile.from_steps([35.0, 45.0], [8.0])
    return run_closed_loop(out, profile, params_file=PARAMS / "pt326.yaml")


class Probe:
    """What a subscriber in play's namespace receives: temperatures (value, stamp, wall time
    of arrival), statuses, and any actuator_command."""

    def __init__(self, node: Node) -> None:
        self.node = node
        self.temperatures: list[tuple[float, int, float]] = []
        self.statuses = []
        self.commands = []
        self.jumps = []
        # A deep history: a replay at --rate 20 is 200 samples a second, and a busy test
        # machine may not take them as fast as that (keep-last 10 would drop the oldest).
        node.create_subscription(Temperature, topics.TEMPERATURE.name, self._on_temperature,
                                 qos_profile(replace(topics.TEMPERATURE.qos, depth=1000)))
        subscription(node, topics.DIAGNOSTICS, lambda m: self.statuses.extend(m.status))
        subscription(node, topics.ACTUATOR_COMMAND, self.commands.append)

    def _on_temperature(self, msg) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self.temperatures.append((msg.temperature, stamp, time.monotonic()))

    def status(self, name: str) -> list[dict]:
        return [{kv.key: kv.value for kv in s.values} | {"_hardware_id": s.hardware_id}
                for s in self.statuses if s.name == name]


def recorded_temperatures(bag) -> list[tuple[float, int]]:
    rows = read_messages(bag, [topics.TEMPERATURE.in_namespace("/")])["/temperature"]
    return [(m.temperature, m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec)
            for _, m in rows]


def raw_messages(bag) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list] = {}
    with AnyReader([bag], default_typestore=TYPESTORE) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append((t, bytes(raw)))
    return out


def play_into(graph: InProcessGraph, parameters: dict, wanted: dict[str, int]) -> PlayNode:
    """play in ``graph``, paused until every topic of ``wanted`` has its subscribers."""
    play = graph.add(PlayNode, parameters={**parameters, "start_paused": True},
                     use_sim_time=False)
    wait_for_subscribers(graph, play, wanted)
    assert play.state == "paused" and play.instants_published == 0
    assert play.resume()
    return play


@pytest.fixture(scope="module")
def replayed(run, tmp_path_factory):
    """The run played at RATE under /replay1 with --clock, recorded on sim time."""
    out = tmp_path_factory.mktemp("replayed")
    with InProcessGraph(namespace="/replay1") as graph:
        recorder = graph.add(BagRecorderNode, out / "bag")  # use_sim_time: follows /clock
        probe = Probe(graph.add(Node, "probe", use_sim_time=False))
        play = play_into(graph, {"bag": str(run.bag), "rate": RATE, "clock": True},
                         {"temperature": 2, "voltage": 1, "setpoint": 1, "active_region": 1,
                          "applied_command": 1, topics.CLOCK.name: 1,
                          topics.DIAGNOSTICS.name: 2})
        assert graph.spin_until(lambda: play.exit_status is not None, timeout=60)
        graph.spin_until(lambda: len(probe.temperatures) >= 161, timeout=5)
        assert play.exit_status == 0 and play.state == "finished"
        names = {"namespace": play.get_namespace(), "recorded": recorder.bag.path}
    return probe, out / "bag", names


def test_the_temperatures_arrive_as_recorded_in_order_at_the_spacing_over_the_rate(run,
                                                                                    replayed):
    probe, _, names = replayed
    assert names["namespace"] == "/replay1"
    recorded = recorded_temperatures(run.bag)
    assert len(recorded) == 161
    assert [(v, s) for v, s, _ in probe.temperatures] == recorded  # byte for byte, in order
    stamps = np.array([s for _, s, _ in probe.temperatures]) * 1e-9
    arrivals = np.array([a for _, _, a in probe.temperatures])
    # the recorded spacing scaled by the rate: arrival time against bag time, slope 1/rate
    slope, _ = np.polyfit(stamps, arrivals, 1)
    assert slope == pytest.approx(1 / RATE, rel=0.05)
    spacing = np.median(np.diff(arrivals))
    assert spacing == pytest.approx(0.1 / RATE, rel=0.25)


def test_no_actuator_command_and_the_statuses_renamed_and_marked_replay(run, replayed):
    probe, bag, _ = replayed
    assert probe.commands == []
    replayed_topics = read_messages(bag)
    assert "/replay1/actuator_command" not in replayed_topics  # recorded: none came
    own = probe.status("pt326 /replay1/play")
    assert own and own[-1]["replay"] == "true" and own[-1]["state"] == "finished"
    assert own[-1]["bag"] == str(run.bag) and own[-1]["rate"] == "4"
    assert own[-1]["recorded_namespace"] == "/" and own[-1]["pass"] == "1"
    assert own[-1]["host"] == socket.gethostname()
    assert float(own[-1]["position_s"]) == pytest.approx(16.0)
    driver = probe.status("pt326 /replay1/driver")
    assert driver and driver[-1]["replay"] == "true" and driver[-1]["samples"] == "161"
    assert driver[-1]["_hardware_id"] == "/replay1/driver"
    assert not [s for s in probe.statuses if not s.hardware_id.startswith("/replay1/")]


def test_a_bag_recorded_from_the_replay_is_the_run_again_and_reports_the_same(run, replayed,
                                                                              tmp_path):
    _, bag, _ = replayed
    original, again = raw_messages(run.bag), raw_messages(bag)
    period = 100_000_000  # ns: the run's sample time
    for name in ("temperature", "voltage", "setpoint", "applied_command", "active_region"):
        want, got = original[f"/{name}"], again[f"/replay1/{name}"]
        assert [d for _, d in got] == [d for _, d in want], name  # every message, as recorded
        # each stamped by the recorder on play's /clock: the recorded time, or (no order
        # between topics in DDS or the executor: replay_schedule.py) a neighbouring instant's
        off = np.array([tg - tw for (tg, _), (tw, _) in zip(got, want)])
        assert np.all(np.abs(off) <= 10 * period), (name, off[off != 0])
    # the figure's data: the temperatures placed by their recorded stamps (the spacing exact,
    # the origin the first message's bag time), the reference and the region in order; the
    # command panel is empty, as play never publishes actuator_command
    a, b = load_run(run.bag), load_run(bag)
    assert b.namespace == "/replay1"
    np.testing.assert_array_equal(b.temperature.y, a.temperature.y)
    np.testing.assert_array_equal(np.diff(b.temperature.t), np.diff(a.temperature.t))
    assert abs(b.temperature.t[0] - a.temperature.t[0]) <= 10 * period * 1e-9
    for series in ("setpoint", "region"):
        np.testing.assert_array_equal(getattr(b, series).y, getattr(a, series).y)
    assert len(a.command.t) == 161 and len(b.command.t) == 0
    # report on it: the same steps, their times within the stamps' spread
    assert report_main([str(bag), "-o", str(tmp_path / "r")]) == 0
    steps, want = steps_of(tmp_path / "r" / "metrics.json"), steps_of(run.metrics_file)
    assert [s["to_degC"] for s in steps] == [s["to_degC"] for s in want] == [35.0, 45.0]
    for got_step, want_step in zip(steps, want):
        for key in ("start_s", "rise_time_s", "settling_time_s"):
            assert got_step[key] == pytest.approx(want_step[key], abs=1.0), key
        assert got_step["overshoot_pct"] == pytest.approx(want_step["overshoot_pct"], abs=1.0)


def test_a_loop_is_a_restart_the_stamps_and_clock_go_back_for_a_node_on_sim_time(run,
                                                                                tmp_path):
    """A window of a namespaced sqlite3 copy, looped: /bench2 -> /replay1, and each pass
    starts the stamps and /clock again at the window's start."""
    bag = tmp_path / "bench2_bag"
    copy_bag(run.bag, bag, "sqlite3", "/bench2")
    with InProcessGraph(namespace="/replay1") as graph:
        probe_node = graph.add(Node, "probe_sim")  # use_sim_time: the graph's /clock
        probe = Probe(probe_node)
        backward = []
        handle = probe_node.get_clock().create_jump_callback(  # noqa: F841 - kept alive
            JumpThreshold(min_forward=None, min_backward=Duration(seconds=-0.5),
                          on_clock_change=False),
            post_callback=lambda jump: backward.append(
                (jump.delta.nanoseconds * 1e-9, probe_node.get_clock().now().nanoseconds)))
        play = play_into(graph, {"bag": str(bag), "rate": 8.0, "clock": True, "loop": True,
                                 "start": 2.0, "end": 3.0},
                         {"temperature": 1, topics.CLOCK.name: 1})
        window = [r for r in recorded_temperatures(run.bag) if 2.0e9 <= r[1] <= 3.0e9]
        assert len(window) == 11
        # the fourth pass's first sample, and the third jump back (its /clock, best effort,
        # may be taken a moment after that sample)
        assert graph.spin_until(lambda: len(probe.temperatures) >= 3 * 11 + 1
                                and len(backward) >= 3, timeout=30)
        passes = play.pass_index + 1
        assert play.exit_status is None  # looping: play goes on until stopped
    got = [(v, s) for v, s, _ in probe.temperatures]
    assert got[:33] == window * 3
    assert passes >= 4
    # rclpy's time source followed /clock back: a backward jump of the window's length per
    # loop, after which the node's clock reads the window's start again
    assert len(backward) >= 3
    assert [d for d, _ in backward[:3]] == pytest.approx([-1.0] * 3, abs=1e-9)
    assert all(now == 2_000_000_000 for _, now in backward[:3])
    status = probe.status("pt326 /replay1/play")
    assert {s["pass"] for s in status} >= {"2", "3"}  # said at each restart


def test_play_refuses_a_namespace_with_a_live_bench(run):
    with InProcessGraph(namespace="/bench2") as graph:
        graph.add(CalibrationNode)  # a live bench's calibration publishes temperature
        play = graph.add(PlayNode, parameters={"bag": str(run.bag)}, use_sim_time=False)
        assert play.exit_status == 2 and play.state == "stopped"
        assert "/bench2/temperature (/bench2/calibration)" in play.problem
        assert play.instants_published == 0 and not play.resume()


def test_play_with_clock_refuses_a_domain_that_has_a_clock(run):
    with InProcessGraph(namespace="/replay3") as graph:
        other = graph.add(Node, "lockstep_driver", use_sim_time=False)
        other.create_publisher(ClockMessage, topics.CLOCK.name, 1)
        play = graph.add(PlayNode, parameters={"bag": str(run.bag), "clock": True},
                         use_sim_time=False)
        assert play.exit_status == 2 and play.instants_published == 0
        assert "/clock (/replay3/lockstep_driver): one clock per ROS domain" in play.problem


def test_waiting_for_subscribers_waits_for_the_first_clock_and_temperature_to_be_acknowledged(
        run, monkeypatch):
    """A writer can match a reader before the reader matches it, and the reader drops what
    it has not matched: with wait_for_subscribers, the first /clock and the first temperature
    wait (up to FIRST_ACK_TIMEOUT_S) until the waited-for subscribers acknowledge them, with
    --clock too; the rest of the run at the usual 0.1 s."""
    from pt326_driver.bag import play as play_module

    waits = []
    original = PlayNode._acknowledged

    def spy(self, pubs, due, timeout_s=play_module.CLOCK_ACK_TIMEOUT_S):
        waits.append(([p.topic_name for p in pubs], timeout_s))
        return original(self, pubs, due, timeout_s)

    monkeypatch.setattr(PlayNode, "_acknowledged", spy)
    with InProcessGraph(namespace="/replay_ack") as graph:
        probe = Probe(graph.add(Node, "probe_ack", use_sim_time=True))
        play = graph.add(PlayNode, parameters={"bag": str(run.bag), "rate": 20.0,
                                               "clock": True, "wait_for_subscribers": 1},
                         use_sim_time=False)
        assert graph.spin_until(lambda: play.exit_status is not None, timeout=60)
    first = [topics_ for topics_, timeout in waits
             if timeout == play_module.FIRST_ACK_TIMEOUT_S]
    assert first[0] == ["/clock"] and "/replay_ack/temperature" in first[1] and len(first) == 2
    assert play.exit_status == 0 and len(probe.temperatures) == 161


# ---- the command line -----------------------------------------------------------------------
def broken_bags(tmp_path, run) -> dict[str, object]:
    unknown = tmp_path / "unknown_storage"
    copy_bag(run.bag, unknown, "mcap", "")
    meta = unknown / "metadata.yaml"
    meta.write_text(meta.read_text().replace("storage_identifier: mcap",
                                             "storage_identifier: tape"))
    (tmp_path / "empty_dir").mkdir()
    silent = tmp_path / "no_messages"
    BagWriter(silent, {"/temperature": topics.TEMPERATURE.type}).close()
    lonely = tmp_path / "no_bench"
    writer = BagWriter(lonely, {"/chatter": "std_msgs/msg/String"})
    writer.write("/chatter", 0, serialize_message(String(data="hello")))
    writer.close()
    return {"unknown": unknown, "empty": tmp_path / "empty_dir", "silent": silent,
            "lonely": lonely}


@pytest.mark.parametrize("args, message", [
    (["{missing}"], "no bag at"),
    (["{empty}"], "not a readable rosbag2 bag"),
    (["{unknown}"], "Storage plugin 'tape' not supported"),
    (["{silent}"], "holds no messages"),
    (["{lonely}"], "holds no bench"),
    (["{bag}", "--rate", "0"], "rate must be within 0.001..1000"),
    (["{bag}", "--rate", "-1"], "rate must be within"),
    (["{bag}", "--rate", "fast"], "invalid float value: 'fast'"),
    (["{bag}", "--rate", "nan"], "rate must be finite"),
    (["{bag}", "--start", "5", "--end", "4"], "--end must be"),
    (["{bag}", "--bench", "/bench9"], "no bench in namespace /bench9"),
    (["{bag}", "--namespace", "/9bad"], "is not a ROS namespace"),
    (["{bag}", "--no-such-option"], "unrecognized arguments: --no-such-option"),
    ([], "no bag given"),
])
def test_bad_input_is_one_error_line_and_exit_2(args, message, run, tmp_path, capsys):
    paths = {**broken_bags(tmp_path, run), "bag": run.bag, "missing": tmp_path / "nope"}
    argv = ["play", *(a.format(**paths) for a in args)]
    assert play_main(argv) == 2
    captured = capsys.readouterr()
    err = captured.err
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    assert message in err and "Traceback" not in err


def test_help_names_every_option_and_parameter_and_starts_nothing(capsys):
    assert play_main(["play", "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: play")
    for option in ("--rate", "--loop", "--start", "--end", "--clock", "--bench",
                   "--start-paused", "--namespace"):
        assert option in out
    assert "rate (double, default 1.0, must be within 0.001..1000, read-only)" in out
    assert "end (double, default .nan" in out and "actuator_command" in out


def test_several_benches_in_one_bag_need_bench(tmp_path, capsys):
    two = tmp_path / "two"
    writer = BagWriter(two, {"/a/temperature": topics.TEMPERATURE.type,
                             "/b/temperature": topics.TEMPERATURE.type})
    writer.write("/a/temperature", 0, serialize_message(Temperature(temperature=30.0)))
    writer.write("/b/temperature", 0, serialize_message(Temperature(temperature=31.0)))
    writer.close()
    assert play_main(["play", str(two)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "several benches (/a, /b)" in err and "--bench" in err


def recorded_in_real_time(src, dst) -> None:
    """The same messages, each at a log time of its own, as a recorder on the wall clock
    writes them: the first instant is then one message (a voltage), not a temperature."""
    with AnyReader([src], default_typestore=TYPESTORE) as reader:
        writer = BagWriter(dst, {c.topic: c.msgtype for c in reader.connections})
        for k, (conn, t, raw) in enumerate(reader.messages()):
            writer.write(conn.topic, t + k * 1000, raw)  # 1 us apart: the order kept
        writer.close()


def test_the_executable_plays_to_the_end_and_stops_clean_on_ctrl_c(run, tmp_path):
    """As a process: a probe in this one, on the same domain, started first, gets the whole
    run (--wait-for-subscribers 1) of a bag recorded in real time; then a looping play stops
    clean on Ctrl-C."""
    play = REPO / ".venv" / "bin" / "play"
    if not play.exists():
        pytest.skip("play is not installed in the venv (make venv)")
    bag = tmp_path / "real_time_bag"
    recorded_in_real_time(run.bag, bag)
    first = min((t, topic) for topic, rows in raw_messages(bag).items() for t, _ in rows)
    assert not first[1].endswith("/temperature")  # what the wait must not stop at
    domain = random.randint(150, 230)  # none of the other tests'
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain)}
    with InProcessGraph(namespace="/replay_cli", domain_id=domain, isolated=False) as graph:
        probe = Probe(graph.add(Node, "probe_cli", use_sim_time=False))
        proc = subprocess.Popen([str(play), str(bag), "--rate", "20",
                                 "--wait-for-subscribers", "1", "--ros-args", "-r",
                                 "__ns:=/replay_cli"], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        try:
            got_all = graph.spin_until(lambda: len(probe.temperatures) >= 161, timeout=60)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert got_all and proc.returncode == 0, err
    assert [(v, s) for v, s, _ in probe.temperatures] == recorded_temperatures(run.bag)
    replayed = sum(len(m) for t, m in raw_messages(bag).items() if t != "/actuator_command")
    assert f"play: finished: {replayed} instants, {replayed} messages" in out  # one each
    assert "not replayed: /actuator_command" in out and "Traceback" not in err
    looping = subprocess.Popen([str(play), str(run.bag), "--loop", "--rate", "50",
                                "--namespace", "/replay_cli"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=env)
    try:
        assert looping.stdout.readline().startswith("play: ")  # up, and playing
        looping.send_signal(signal.SIGINT)
        out, err = looping.communicate(timeout=30)
    finally:
        if looping.poll() is None:
            looping.kill()
    assert looping.returncode == 0, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err
