"""The packages as a ROS 2 workspace: colcon build, the layout `ros2 run` uses, a node run
from the install tree as its own process with a parameter file, and the same executables on
PATH in the project's virtual environment."""

import os
import re
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from conftest import PARAMS, REPO

PACKAGES = ("pt326_sim", "pt326_driver", "pt326_control", "pt326_identification")


def console_scripts(pkg):
    text = (REPO / pkg / "setup.py").read_text()
    return re.findall(r"'([a-z_0-9]+) = [a-z_0-9.]+:[a-z_0-9]+'", text)


def test_every_package_is_a_format3_ament_python_package():
    for pkg in PACKAGES:
        root = ET.parse(REPO / pkg / "package.xml").getroot()
        assert root.get("format") == "3"
        assert root.findtext("name") == pkg
        assert root.find("export/build_type").text == "ament_python"
        assert (REPO / pkg / "resource" / pkg).is_file()
        cfg = (REPO / pkg / "setup.cfg").read_text()
        assert f"install_scripts=$base/lib/{pkg}" in cfg


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    base = tmp_path_factory.mktemp("ws")
    colcon = Path(sys.executable).with_name("colcon")
    subprocess.run([str(colcon), "--log-base", str(base / "log"), "build", "--base-paths",
                    str(REPO), "--build-base", str(base / "build"), "--install-base",
                    str(base / "install")], check=True, capture_output=True, cwd=base,
                   timeout=300)
    return base / "install"


def ros_env(install):
    """What `source install/setup.bash` gives a shell: the ament prefixes and PYTHONPATH."""
    env = dict(os.environ)
    prefixes = [str(install / p) for p in PACKAGES]
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(prefixes)
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    env["PYTHONPATH"] = os.pathsep.join(str(Path(p) / "lib" / py / "site-packages")
                                        for p in prefixes)
    return env


def test_colcon_installs_each_executable_where_ros2_run_looks(install):
    for pkg in PACKAGES:
        assert (install / pkg / "share" / "ament_index" / "resource_index" / "packages" /
                pkg).is_file()
        assert (install / pkg / "share" / pkg / "package.xml").is_file()
        for exe in console_scripts(pkg):
            path = install / pkg / "lib" / pkg / exe
            assert path.is_file() and os.access(path, os.X_OK), path


def ros2_run_path(install, pkg, exe):
    """Resolve an executable exactly as `ros2 run` does: ament index prefix + lib/<pkg>."""
    code = ("from ament_index_python.packages import get_package_prefix; import sys; "
            "print(get_package_prefix(sys.argv[1]))")
    prefix = subprocess.run([sys.executable, "-c", code, pkg], env=ros_env(install),
                            capture_output=True, text=True, check=True).stdout.strip()
    return Path(prefix) / "lib" / pkg / exe


def test_ros2_run_finds_and_runs_the_experiment_from_the_install_tree(install):
    exe = ros2_run_path(install, "pt326_control", "closed_loop_experiment")
    assert exe.is_relative_to(install)
    out = subprocess.run([str(exe), "--help"], env=ros_env(install), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "closed-loop experiment" in out.stdout


def test_switching_pi_runs_as_its_own_process_with_the_params_file(install):
    """`ros2 run pt326_control switching_pi --ros-args --params-file params/pt326.yaml`, then
    a temperature and a setpoint from this process: it answers with a command; Ctrl-C ends
    it cleanly."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Float64

    domain = 1 + os.getpid() % 101  # valid on Linux (<= 101); the namespace keeps runs apart
    ns = f"/ws_test_{os.getpid()}"
    env = ros_env(install)
    env["ROS_DOMAIN_ID"] = str(domain)
    exe = ros2_run_path(install, "pt326_control", "switching_pi")
    proc = subprocess.Popen([str(exe), "--ros-args", "--params-file", str(PARAMS / "pt326.yaml"),
                             "-p", "kp:=[2.0, 2.0, 2.0]", "-p", "form:=positional",
                             "-r", f"__ns:={ns}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node("probe", context=ctx, namespace=ns)
        commands = []
        node.create_subscription(Float64, "actuator_command", lambda m: commands.append(m.data), 10)
        temp_pub = node.create_publisher(Temperature, "temperature", 10)
        sp_pub = node.create_publisher(Float64, "setpoint", 10)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)

        def spin_until(cond, timeout):
            end = time.monotonic() + timeout
            while not cond() and time.monotonic() < end:
                executor.spin_once(timeout_sec=0.05)
            return cond()

        # wait for the peer (discovery between processes can take a few seconds)
        assert spin_until(lambda: node.count_subscribers("temperature") > 0
                          and node.count_subscribers("setpoint") > 0
                          and node.count_publishers("actuator_command") > 0, 30), proc.poll()
        # hand-shake: a setpoint, then temperatures until an answer that is not the 0 V the
        # node gives before it has a setpoint (no fixed sleep for discovery)
        def answered():
            sp_pub.publish(Float64(data=45.0))  # as `ros2 topic pub --once /setpoint ...`
            spin_until(lambda: False, 0.05)
            temp_pub.publish(Temperature(temperature=44.0))
            return spin_until(lambda: any(c != 0.0 for c in commands), 0.2)

        assert spin_until(answered, 20)
        first = next(c for c in commands if c != 0.0)
        # kp 2.0 (and the positional law) from the command line over the params file (whose
        # law is predictive); region I's ki and the
        # feedforward map from the file: the first answer from rest, with e = 1 degC, is
        # kp e + ki Ts/2 e + u_ff(45) - u_ff(44) (the integrator preset from the measurement)
        from pt326_control.controllers.switching_pi import SwitchingPIConfig
        from pt326_sim.facts import STAIRCASE_INPUTS, STAIRCASE_TEMPERATURES

        ff = SwitchingPIConfig(feedforward_temperatures=STAIRCASE_TEMPERATURES,
                               feedforward_inputs=STAIRCASE_INPUTS).feedforward
        expected = 2.0 * 1.0 + 0.11 * 0.1 / 2 * 1.0 + ff(45.0) - ff(44.0)
        assert first == pytest.approx(expected, abs=1e-6)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate()
    assert proc.returncode == 0, out


def test_every_executable_is_on_path_in_the_virtual_environment():
    bindir = Path(sys.executable).parent
    names = [exe for pkg in PACKAGES for exe in console_scripts(pkg)]
    assert {"driver", "calibration", "switching_pi", "setpoint_profile"} <= set(names)
    for exe in names:
        assert (bindir / exe).is_file(), f"{exe} is not on PATH in {bindir}"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_the_driver_process_writes_zero_volts_when_stopped(sig, tmp_path):
    """Ctrl-C or SIGTERM to `driver`: it ends cleanly and says the heater is at 0 V."""
    exe = Path(sys.executable).with_name("driver")
    env = dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() + 7) % 101))
    proc = subprocess.Popen([str(exe), "--ros-args", "-r", f"__ns:=/sig_{os.getpid()}"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:  # up and sampling
        if "driver up" in line:
            break
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "heater at 0 V" in out


def test_colcon_installs_the_console_page_and_its_vendored_chart(install):
    py = f"python{sys.version_info.major}.{sys.version_info.minor}"
    static = (install / "pt326_control" / "lib" / py / "site-packages" / "pt326_control" /
              "console" / "static")
    for name in ("index.html", "console.js", "console.css", "vendor/uplot-1.6.32/LICENSE",
                 "vendor/uplot-1.6.32/uPlot.iife.min.js", "vendor/uplot-1.6.32/uPlot.min.css"):
        assert (static / name).is_file(), name
    page = (static / "index.html").read_text()
    assert "http" not in page.replace("http-equiv", "")  # every asset local: no CDN
