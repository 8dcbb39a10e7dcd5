"""A bench as separate processes in a namespace, as `ros2 run` starts them: driver,
calibration, switching_pi and `record`, the setpoints from setpoint_profile; `report` on the
bag gives the figure and the metrics. And a params file reaches nodes started in a namespace."""

import json
import os
import re
import signal
import time

import pytest

from bench_processes import Proc, bench_env
from conftest import PARAMS

COUNT = re.compile(r"(\w+) (\d+)")


def counts(line: str) -> dict[str, int]:
    """`record: 3 s, 120 messages (+40): voltage 30, temperature 30, ...` -> {topic: n}."""
    return {k: int(v) for k, v in COUNT.findall(line.split(":", 2)[-1])}


def recorded(topics, at_least=1):
    return lambda line: line.startswith("record: ") and "messages" in line and all(
        counts(line).get(t, 0) >= at_least for t in topics)


def test_a_namespaced_bench_in_processes_is_recorded_and_reported(tmp_path):
    ns = f"/bench_{os.getpid()}"
    env = bench_env()
    ros = ["--ros-args", "-r", f"__ns:={ns}", "--params-file", str(PARAMS / "pt326.yaml")]
    bag = tmp_path / "run" / "bag"
    procs = [Proc("record", "-o", str(bag), "--progress", "1", *ros, env=env)]
    try:
        procs += [Proc(exe, *ros, env=env) for exe in ("driver", "calibration", "switching_pi")]
        # the loop is closed once the recorder sees samples, their temperatures and answers
        record = procs[0]
        record.wait_for(recorded(["voltage", "temperature", "actuator_command",
                                  "applied_command"]), timeout=60)
        profile = Proc("setpoint_profile", "--ros-args", "-r", f"__ns:={ns}",
                       "-p", "setpoints:=[35.0, 40.0]", "-p", "durations:=[6.0]", env=env)
        procs.append(profile)
        profile.wait_for(lambda line: "profile finished" in line, timeout=60)
        mark = len(record.lines)
        record.wait_for(recorded(["setpoint"], 2), after=mark, timeout=30)  # both steps in
        for proc in reversed(procs[1:]):  # the recorder last: it keeps the others' last words
            assert proc.stop() == 0, proc.output
        assert "heater at 0 V" in procs[1].output
        assert record.stop() == 0, record.output
        assert f"record: closed {bag}" in record.output
    finally:
        for proc in procs:
            proc.kill()

    report = Proc("report", str(bag), env=env)
    assert report.proc.wait(120) == 0, report.output
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["namespace"] == ns
    assert [s["to_degC"] for s in metrics["steps"]][-2:] == [35.0, 40.0]
    assert abs(metrics["steps"][-1]["steady_state_error_degC"]) < 1.0  # it controlled
    assert (tmp_path / "run" / "closed_loop.png").stat().st_size > 10_000


def test_record_stops_on_sigterm_and_closes_a_readable_bag(tmp_path):
    from pt326_driver.bag.bag_io import bag_topics

    bag = tmp_path / "bag"
    env = bench_env(3)
    record = Proc("record", "-o", str(bag), "--namespace", "bench_t", "--progress", "1",
                  env=env)
    try:
        record.wait_for(lambda line: line.startswith("record: ") and "messages" in line, 30)
        assert record.stop(signal.SIGTERM) == 0, record.output
    finally:
        record.kill()
    assert "/bench_t/voltage" in bag_topics(bag) and "/diagnostics" in bag_topics(bag)


@pytest.mark.parametrize("argv, message", [
    (["--namespace", "not a namespace"], "is not a ROS namespace"),
    (["-o", "{tmp}"], "exists"),
])
def test_record_refuses_bad_input_in_one_line(argv, message, tmp_path):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    proc = Proc("record", *argv, env=bench_env(5))
    assert proc.proc.wait(60) == 2
    assert proc.output.startswith("error: ") and message in proc.output
    assert "Traceback" not in proc.output


def test_a_params_file_reaches_nodes_started_in_a_namespace(tmp_path):
    """/**/calibration values that are not the defaults, a node in /bench_<pid>: the
    temperature it publishes carries them."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Float64

    params = tmp_path / "bench.yaml"
    params.write_text("/**/calibration:\n  ros__parameters:\n"
                      "    frame_id: bench2_thermistor\n    variance: 0.25\n")
    ns = f"/bench_{os.getpid()}"
    env = bench_env(9)
    node_proc = Proc("calibration", "--ros-args", "-r", f"__ns:={ns}", "--params-file",
                     str(params), env=env)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("probe", context=ctx, namespace=ns)
        got = []
        node.create_subscription(Temperature, "temperature", got.append, 10)
        pub = node.create_publisher(Float64, "voltage", 10)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        node_proc.wait_for(lambda line: "calibration up" in line, 60)
        for _ in range(600):  # until the peer answers (discovery takes a few seconds)
            pub.publish(Float64(data=0.0))
            executor.spin_once(timeout_sec=0.1)
            if got:
                break
        assert got, node_proc.output
        assert got[0].header.frame_id == "bench2_thermistor" and got[0].variance == 0.25
        assert got[0].temperature == pytest.approx(38.1792)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        assert node_proc.stop() == 0, node_proc.output


def test_repeated_sigints_stop_the_driver_and_record_cleanly(tmp_path):
    """What `ros2 launch` does on Ctrl-C (the terminal signals the process group, then launch
    signals each node), and more: no KeyboardInterrupt traceback, the heater at 0 V, the bag
    closed, exit status 0."""
    from pt326_driver.bag.bag_io import bag_topics

    env = bench_env(11)
    ns = ["--ros-args", "-r", f"__ns:=/twice_{os.getpid()}"]
    procs = [Proc("driver", *ns, env=env),
             Proc("record", "-o", str(tmp_path / "bag"), "--progress", "1", *ns, env=env)]
    try:
        procs[0].wait_for(lambda line: "driver up" in line, 60)
        procs[1].wait_for(lambda line: "messages" in line, 60)
        for proc in procs:  # Ctrl-C, and more of them all through the shutdown
            deadline = time.monotonic() + 30
            while proc.proc.poll() is None and time.monotonic() < deadline:
                proc.proc.send_signal(signal.SIGINT)
                time.sleep(0.005)
        for proc in procs:
            assert proc.stop() == 0, proc.output
            assert "Traceback" not in proc.output and "KeyboardInterrupt" not in proc.output
    finally:
        for proc in procs:
            proc.kill()
    assert "heater at 0 V" in procs[0].output
    assert "/twice_" in next(iter(bag_topics(tmp_path / "bag")))


def test_the_params_file_keeps_its_shared_section_last():
    """rcl applies a file's sections in the order their keys first appear, and -p on the
    command line joins the /** section: with /** first, `--params-file params/pt326.yaml
    -p backend:=usb1208fs` would silently keep /**/driver's backend (test_workspace checks
    a -p kp override through a process)."""
    import yaml

    keys = list(yaml.safe_load((PARAMS / "pt326.yaml").read_text()))
    assert keys[-1] == "/**" and keys.count("/**") == 1
