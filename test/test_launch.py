"""The launch file pt326_control/launch/bench.launch.py: its structure, always (it parses, its
executables exist in the packages, its arguments are the documented ones, it is installed);
and, where `ros2 launch` and the packages' ament index are available (a ROS 2 install, or the
ros2cli harness), a namespaced bench launched, recorded and reported."""

import ast
import json
import os
import re
import shutil
import signal
import subprocess
import threading
import time

import pytest

from conftest import REPO

LAUNCH = REPO / "pt326_control" / "launch" / "bench.launch.py"
#: the documented arguments (docs/real_bench.md) and their defaults
ARGUMENTS = {"backend": "simulated", "namespace": "", "params_file": None, "record": "false",
             "console": "false", "use_sim_time": "false", "discovery_range": "LOCALHOST"}
#: issue 10's console is started by name, when installed
OPTIONAL_EXECUTABLES = {("pt326_control", "console")}


def calls(tree, name):
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def keywords(call):
    return {k.arg: k.value for k in call.keywords}


def console_scripts(pkg):
    text = (REPO / pkg / "setup.py").read_text()
    return set(re.findall(r"'([a-z_0-9]+) = [a-z_0-9.]+:[a-z_0-9]+'", text))


@pytest.fixture(scope="module")
def tree():
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def test_the_launch_file_declares_the_documented_arguments(tree):
    declared = {}
    for call in calls(tree, "DeclareLaunchArgument"):
        default = keywords(call).get("default_value")
        declared[call.args[0].value] = (default.value if isinstance(default, ast.Constant)
                                        else None)
    assert declared == ARGUMENTS
    docs = (REPO / "docs" / "real_bench.md").read_text()
    assert all(f"`{name}`" in docs for name in ARGUMENTS)


def test_every_executable_it_starts_exists_in_its_package(tree):
    started = set()
    for call in calls(tree, "Node"):
        kw = keywords(call)
        package, executable = kw["package"].value, kw["executable"].value
        started.add(executable)
        assert "namespace" in kw  # every node of the bench in the bench's namespace
        if (package, executable) in OPTIONAL_EXECUTABLES:
            assert "condition" in kw  # started only when asked for, so it may be absent
            continue
        assert executable in console_scripts(package), (package, executable)
    assert {"driver", "calibration", "switching_pi", "record", "console"} == started


def test_it_keeps_discovery_on_this_machine_unless_told_and_is_installed(tree):
    env = calls(tree, "SetEnvironmentVariable")
    assert len(env) == 1 and env[0].args[0].value == "ROS_AUTOMATIC_DISCOVERY_RANGE"
    assert ARGUMENTS["discovery_range"] == "LOCALHOST"
    setup = (REPO / "pt326_control" / "setup.py").read_text()
    assert "('share/' + package_name + '/launch', glob('launch/*.launch.py'))" in setup
    assert "'../params/pt326.yaml'" in setup  # the default params_file, installed beside it


# ---- run it, where ros2 launch exists ----------------------------------------------------------
def ros2_launch_or_skip():
    try:
        import launch  # noqa: F401
        import launch_ros  # noqa: F401
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError as exc:
        pytest.skip(f"launch/launch_ros are not installed (not on PyPI): {exc}")
    ros2 = shutil.which("ros2")
    if ros2 is None:
        pytest.skip("no ros2 command on PATH")
    try:
        share = get_package_share_directory("pt326_control")
    except PackageNotFoundError:
        pytest.skip("pt326_control is not in the ament index (colcon build, source it)")
    if not os.path.isfile(os.path.join(share, "launch", "bench.launch.py")):
        pytest.skip("the installed pt326_control has no launch file (rebuild)")
    return ros2


def test_ros2_launch_starts_a_namespaced_bench_that_records_and_stops_cleanly(tmp_path):
    ros2 = ros2_launch_or_skip()
    from pt326_control.report import main as report_main

    ns = f"/launched_{os.getpid()}"
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() + 13) % 101),
               PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([ros2, "launch", "pt326_control", "bench.launch.py",
                             f"namespace:={ns}", "record:=true"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    lines = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()

    def temperatures(line):
        found = re.search(r"^\[record-\d+\] record: .* temperature (\d+),", line)
        return int(found.group(1)) if found else -1

    def wait_for(predicate, timeout=90.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            hit = next((line for line in list(lines) if predicate(line)), None)
            if hit is not None:
                return hit
            time.sleep(0.2)
        raise AssertionError("".join(lines))

    try:
        wait_for(lambda line: temperatures(line) > 0)
        pub = subprocess.run([ros2, "topic", "pub", "-w", "2", "--times", "3",
                              f"{ns}/setpoint", "std_msgs/msg/Float64", "{data: 40.0}"],
                             env=env, capture_output=True, text=True, timeout=60)
        assert pub.returncode == 0, pub.stdout + pub.stderr
        at = temperatures(wait_for(lambda line: "setpoint 3," in line))
        wait_for(lambda line: temperatures(line) > at + 100)  # 10 s at 40 degC
    finally:
        os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C: the whole process group
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    out = "".join(lines)
    assert proc.returncode == 0, out
    assert "process has died" not in out and "Traceback" not in out, out
    assert "heater at 0 V" in out
    bags = list(tmp_path.glob("runs/*/bag"))
    assert len(bags) == 1, out
    assert report_main([str(bags[0])]) == 0
    metrics = json.loads((bags[0].parent / "metrics.json").read_text())
    assert metrics["namespace"] == ns and metrics["steps"][-1]["to_degC"] == 40.0
    # the bag ends with the heater at 0 V: the recorder closed after the driver's last words
    from test_bench_stop import bag_in_order
    messages = bag_in_order(bags[0], {f"{ns}/applied_command", "/diagnostics"})
    applied = [(t, m.data) for t, topic, m in messages if topic.endswith("applied_command")]
    assert max(v for _, v in applied) > 0.5 and applied[-1][1] == 0.0, applied[-5:]
    last_t, last = [(t, st) for t, topic, m in messages if topic == "/diagnostics"
                    for st in m.status if st.hardware_id == f"{ns}/driver"][-1]
    assert last.message == "stopped: heater at 0 V" and last_t >= applied[-1][0]


def test_launch_arguments_outrank_the_params_file(tmp_path):
    """use_sim_time:=true gives a lock-step driver although the params file sets lockstep
    false for /**/driver (the arguments reach the nodes as -p, above every params file)."""
    ros2 = ros2_launch_or_skip()
    params = tmp_path / "bench.yaml"
    params.write_text("/**/driver:\n  ros__parameters:\n    lockstep: false\n"
                      "    backend: usb1208fs\n")
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() + 17) % 101))
    proc = subprocess.Popen([ros2, "launch", "pt326_control", "bench.launch.py",
                             f"namespace:=/args_{os.getpid()}", "use_sim_time:=true",
                             f"params_file:={params}"], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if "driver up" in line or "process has died" in line:
                break
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            rest, _ = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            rest, _ = proc.communicate()
    out = "".join(lines) + rest
    assert "driver up: backend simulated, Ts 0.1 s, lock-step" in out, out
    assert proc.returncode == 0 and "Traceback" not in out, out


def test_the_bench_stops_as_a_whole_when_the_driver_exits(tree):
    """OnProcessExit on the driver's action -> one line (LogInfo) and the Shutdown event with
    the same reason, from orderly_stop.driver_exit_line."""
    handlers = calls(tree, "OnProcessExit")
    assert len(handlers) == 1
    kw = keywords(handlers[0])
    assert kw["target_action"].id == "driver" and kw["on_exit"].id == "_bench_down"
    driver = next(n for n in ast.walk(tree) if isinstance(n, ast.Assign)
                  and getattr(n.targets[0], "id", None) == "driver")
    assert keywords(driver.value)["executable"].value == "driver"
    bench_down = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)
                      and n.name == "_bench_down")
    assert [c.func.id for c in calls(bench_down, "LogInfo") + calls(bench_down, "EmitEvent")
            + calls(bench_down, "Shutdown")] == ["LogInfo", "EmitEvent", "Shutdown"]
    assert calls(bench_down, "driver_exit_line")
    assert calls(tree, "RegisterEventHandler")


def test_ros2_launch_stops_the_bench_when_the_driver_exits(tmp_path):
    """Issue 22: `backend:=usb1208fs` with no DAQ attached. The driver says why and exits 2;
    the launch then stops calibration and switching_pi too, with one line saying why, instead
    of leaving them running with nothing to say the bench is dead."""
    ros2 = ros2_launch_or_skip()
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() + 19) % 101),
               PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([ros2, "launch", "pt326_control", "bench.launch.py",
                             f"namespace:=/nodaq_{os.getpid()}", "backend:=usb1208fs"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=90)  # it ends by itself: no signal is sent
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, _ = proc.communicate()
        raise AssertionError(f"the bench ran on without its driver:\n{out}") from None
    assert "the driver exited with status 2 (its error line above says why): stopping the "\
        "whole bench" in out, out
    assert out.count("stopping the whole bench") == 1, out
    assert "was required: shutting down" not in out, out  # one line, ours
    assert "Traceback" not in out, out
    for node in ("calibration", "switching_pi"):
        assert re.search(rf"\[{node}-\d+\]: process has finished cleanly", out) or \
            re.search(rf"\[INFO\] \[{node}-\d+\]: process has finished", out), out
