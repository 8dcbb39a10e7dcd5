"""The params file `commission` deploys is taken as it is by the nodes the launch file starts:
driver, calibration and switching_pi started as `ros2 run` does (the virtual environment's
console scripts) in a namespace with `--params-file params.yaml`, each node's parameter
service answers with the deployed values; and, where the ros2cli harness (or a ROS 2
install) is there, the same through `ros2 launch pt326_control bench.launch.py`."""

import os
import signal
import subprocess
import threading

import pytest

from pt326_driver.ros.params_files import node_values, read_params_file
from pt326_identification.commissioning import commission

from bench_processes import Proc, bench_env

NODES = {"driver": "driver up", "calibration": "calibration up", "switching_pi": None}


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    """A bench commissioned on a unit that is not the paper's (hole 2, throttle 50 deg)."""
    out = tmp_path_factory.mktemp("commissioned") / "c"
    assert commission.main(["--output-dir", str(out), "--sensor-position", "2",
                            "--throttle", "50", "--seed", "5"]) == 0
    return out / "params.yaml"


def expected_values(data: dict, name: str) -> tuple[dict, dict]:
    """(the node's own section's values, the /** section's): flattened as ROS does (what
    the node ends with: ``node_values``, the sections in the file's order)."""
    own = node_values({k: v for k, v in data.items() if k != "/**"}, name)
    shared = node_values({"/**": data["/**"]}, name)
    return own, shared


def _python(value):
    """A parameter's value as the YAML gives it (arrays as lists)."""
    return value if isinstance(value, str) or not hasattr(value, "__len__") else list(value)


def _same(a, b) -> bool:
    if isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(b, float) or isinstance(a, float):
        return a == pytest.approx(b, rel=1e-12, abs=1e-12)
    return a == b


def check_nodes_take_the_file(ns: str, env: dict, data: dict, timeout: float = 90.0) -> None:
    """Each node's parameter service (waited for) gives the file's values: every value of
    the node's own section, and those of the /** section the node declares."""
    import rclpy
    from rcl_interfaces.msg import ParameterType
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("deployed_probe", context=ctx, namespace=ns)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        for name in NODES:
            own, shared = expected_values(data, name)
            assert own, name
            client = AsyncParameterClient(node, f"{ns}/{name}")
            assert client.wait_for_services(timeout_sec=timeout), name
            future = client.list_parameters()
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            declared = set(future.result().result.names)
            assert set(own) <= declared, (name, sorted(set(own) - declared))
            # the /** values this node declares (a get of an undeclared name gets nothing)
            names = sorted(set(own) | (set(shared) & declared))
            future = client.get_parameters(names)
            executor.spin_until_future_complete(future, timeout_sec=30.0)
            got = dict(zip(names, future.result().values, strict=True))
            for key, want in node_values(data, name).items():  # in the file's order
                if key in got:
                    assert got[key].type != ParameterType.PARAMETER_NOT_SET, (name, key)
                    value = _python(parameter_value_to_python(got[key]))
                    assert _same(value, want), (name, key, value, want)
            assert {"sample_time", "output_limits"} <= set(got) or name == "calibration"
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_the_deployed_file_is_what_the_nodes_run_with(deployed):
    data = read_params_file(deployed)
    driver = node_values(data, "driver")
    assert driver["sim.sensor_position"] == 2 and driver["sim.throttle_deg"] == 50.0
    assert node_values(data, "switching_pi")["form"] == "predictive"
    ns = f"/commissioned_{os.getpid()}"
    env = bench_env(29)
    procs = {name: Proc(name, "--ros-args", "-r", f"__ns:={ns}", "--params-file",
                        str(deployed), env=env) for name in NODES}
    try:
        for name, up in NODES.items():
            if up:
                procs[name].wait_for(lambda line, up=up: up in line, 90)
        check_nodes_take_the_file(ns, env, data)
        for proc in procs.values():
            assert proc.proc.poll() is None, proc.output  # still running
            assert "Traceback" not in proc.output and "error:" not in proc.output, proc.output
    finally:
        codes = {name: proc.stop() for name, proc in procs.items()}
    assert codes == {name: 0 for name in NODES}, {n: p.output for n, p in procs.items()}


def test_ros2_launch_takes_the_deployed_file(deployed, tmp_path):
    from test_launch import ros2_launch_or_skip

    ros2 = ros2_launch_or_skip()
    data = read_params_file(deployed)
    ns = f"/launched_commissioned_{os.getpid()}"
    env = bench_env(31)
    proc = subprocess.Popen([ros2, "launch", "pt326_control", "bench.launch.py",
                             f"namespace:={ns}", f"params_file:={deployed}"], cwd=tmp_path,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, start_new_session=True)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        check_nodes_take_the_file(ns, env, data)
        assert proc.poll() is None, "".join(lines)
    finally:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        reader.join(10)  # what the bench said last
    out = "".join(lines)
    assert proc.returncode == 0 and "Traceback" not in out, out
    assert "heater at 0 V" in out
