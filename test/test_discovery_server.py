"""``discovery_server``: the wheels' Fast DDS Discovery Server with its library path set, and a
bench found through it on this machine (loopback only; test_lab_network.py does it across
network namespaces).

The wheels' bare ``fast-discovery-server`` does not start (its libraries are not on the
loader's path); the wrapper does, takes the server's own options, and the server itself gets
the signals (SIGTERM: a clean shut-down, status 0). A bench whose nodes are the server's
clients is found by a console, which makes itself a super client.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import time
import urllib.request

from pt326_driver.ros.discovery_server import (
    library_dirs,
    server_environment,
    server_executable,
    wheels_site_packages,
)

from bench_processes import BIN, Proc, bench_env


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bare_environment() -> dict:
    """This environment without any library path (as a new shell has it)."""
    return {k: v for k, v in os.environ.items()
            if k not in ("LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}


def test_the_bare_server_lacks_its_libraries_and_the_found_directories_are_enough():
    exe = server_executable()
    assert exe is not None and exe.parent == BIN
    bare = subprocess.run([str(exe), "-h"], env=bare_environment(), capture_output=True,
                          text=True, timeout=30)
    assert bare.returncode != 0 and "cannot open shared object file" in bare.stderr
    dirs = library_dirs(exe, wheels_site_packages())
    assert any(d.name.startswith("ros_") and d.name.endswith(".libs") for d in dirs)
    helped = subprocess.run([str(exe), "-h"], env=server_environment(bare_environment(), dirs),
                            capture_output=True, text=True, timeout=30)
    assert "--server-id" in helped.stdout, helped.stderr


def test_the_wrapper_runs_the_server_with_its_options_and_it_stops_on_sigterm():
    port = free_udp_port()
    proc = Proc("discovery_server", "-i", "0", "-l", "127.0.0.1", "-p", str(port),
                env=bare_environment())
    try:
        proc.wait_for(lambda line: f"UDPv4:[127.0.0.1]:{port}" in line, timeout=30)
        assert proc.stop(signal.SIGTERM) == 0
        assert "Server shut down" in proc.output
    finally:
        proc.kill()


def test_a_console_finds_a_bench_through_the_server_as_a_super_client(tmp_path):
    port = free_udp_port()
    env = {**bench_env(offset=11), "ROS_DISCOVERY_SERVER": f"127.0.0.1:{port}",
           "ROS_LOG_DIR": str(tmp_path / "log")}
    env.pop("ROS_AUTOMATIC_DISCOVERY_RANGE")
    procs = [Proc("discovery_server", "-i", "0", "-l", "127.0.0.1", "-p", str(port), env=env)]
    try:
        procs[0].wait_for(lambda line: "Server is running" in line, timeout=30)
        ns = ["--ros-args", "-r", "__ns:=/bench5"]
        procs += [Proc("driver", *ns, "-p", "lockstep:=false", env=env),
                  Proc("calibration", *ns, env=env), Proc("switching_pi", *ns, env=env)]
        console = Proc("console", "--port", "0", env=env)  # ROS_SUPER_CLIENT: by itself
        procs.append(console)
        url = console.wait_for(lambda line: line.startswith("console: http"), 60).split()[1]
        deadline = time.monotonic() + 60
        while True:
            with urllib.request.urlopen(url + "api/benches", timeout=10) as r:
                if "/bench5" in json.loads(r.read())["benches"]:
                    with urllib.request.urlopen(url + "api/state?bench=/bench5",
                                                timeout=10) as s:
                        readouts = json.loads(s.read())["readouts"]
                    if readouts["temperature"] is not None and readouts["command"] is not None:
                        break
            assert time.monotonic() < deadline, console.output
            time.sleep(0.2)
        assert 15.0 < readouts["temperature"] < 60.0
    finally:
        for p in reversed(procs):
            p.stop()
