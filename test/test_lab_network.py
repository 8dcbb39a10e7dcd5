"""A teaching lab across hosts over DDS, in CI: network namespaces stand in for the PCs.

Three benches, each on a host of its own (driver, calibration and switching_pi in one
process, real time), a Fast DDS Discovery Server (``discovery_server``) on a fourth host and
the ``console`` on a fifth, all on one bridge with no uplink (10.241.0.0/24, inside the
test's namespaces only; nothing is sent anywhere else). The console, a super client by
itself, lists all three in ``/api/fleet`` with the host each driver says it runs on; a cut
cable turns that bench ``"lost"`` within 5 s and ``"live"`` again within 15 s of its
return, and while it is cut the bench goes on controlling (its loop is local: no watchdog,
the commands keep coming). Chromium on the console's host sees every tile (where chromium is
installed). The console is bound beyond its host's loopback, so every control needs a token:
from the console's host, with the instructor's token, a setpoint for a group of two benches
reaches exactly those two controllers (the third keeps its own), and "heater off all" holds
every driver at 0 V, its status saying so, for as long as it is held, whatever its controller
asks; released, they heat again. And one bench split over two hosts (the driver and
calibration on one, switching_pi on another): a cut cable to the controller holds the heater
at 0 V from the driver's ``command_timeout_samples``-th sample without a command (3 of 0.1 s),
read from the driver's own per-sample record, and it stays off until the mended cable brings a
fresh command.
Skipped without root or ``ip netns``.
"""

from __future__ import annotations

import json
import os
import sys
import time

import pytest
from cdp_browser import CHROMIUM
from lab_network import HERE, LabNetwork, netns_available

from bench_processes import BIN

why_not = netns_available()
pytestmark = pytest.mark.skipif(why_not is not None, reason=why_not or "")

BENCHES = {"h1": "/bench1", "h2": "/bench2", "h3": "/bench3"}
SERVER_PORT = 11811
INSTRUCTOR_TOKEN, STUDENT_TOKEN = "instructor-lab-token", "student-of-bench2"


def fleet_answer(line: str) -> dict | None:
    if not line.startswith("answer "):
        return None
    return {b["namespace"]: b for b in json.loads(line[len("answer "):])["benches"]}


def bench_state(line: str) -> dict | None:
    return json.loads(line[len("bench "):]) if line.startswith("bench ") else None


@pytest.fixture
def lab(tmp_path):
    net = LabNetwork(f"pt{os.getpid() % 100000}")
    try:
        server = net.add_host("ds", 2)
        for k, host in enumerate(BENCHES, start=11):
            net.add_host(host, k)
        net.add_host("console", 20)
        env = {**os.environ, "ROS_DOMAIN_ID": "42", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
               "ROS_DISCOVERY_SERVER": f"{server}:{SERVER_PORT}", "PYTHONUNBUFFERED": "1",
               "ROS_LOG_DIR": str(tmp_path / "log"), "RCUTILS_COLORIZED_OUTPUT": "0"}
        env.pop("ROS_SUPER_CLIENT", None)
        yield net, env, tmp_path
    finally:
        net.close()


def test_three_benches_on_three_hosts_one_console_and_a_cut_cable(lab):
    net, env, tmp_path = lab
    ds = net.run("ds", [str(BIN / "discovery_server"), "-i", "0", "-l", net.hosts["ds"],
                        "-p", str(SERVER_PORT)], env)
    ds.wait_for(lambda line: "Server is running" in line, timeout=30)
    benches = {host: net.run(host, [sys.executable, str(HERE / "lab_network.py"), "bench",
                                    ns], env) for host, ns in BENCHES.items()}
    students = tmp_path / "students.txt"
    students.write_text(f"/bench2 {STUDENT_TOKEN}\n")
    console = net.run("console", [str(BIN / "console"), "--host", "0.0.0.0", "--port", "8326",
                                  "--token", INSTRUCTOR_TOKEN, "--students", str(students),
                                  "--runs-dir", str(tmp_path / "runs")], env)
    console.wait_for(lambda line: line.startswith("console: http://127.0.0.1:8326/"), 90)
    probe = net.run("console", [sys.executable, str(HERE / "lab_network.py"), "probe",
                                "http://127.0.0.1:8326/api/fleet"], env)

    # all three found, live, each on its own host, each with the setpoint it holds
    def all_live(line):
        fleet = fleet_answer(line)
        return fleet is not None and set(fleet) == set(BENCHES.values()) and all(
            b["state"] == "live" and b["host"] and b["setpoint_degC"] == 40.0
            for b in fleet.values())

    index, _, line = probe.wait_for(all_live, timeout=120)
    fleet = fleet_answer(line)
    hosts = {ns: f"lab-{host}" for host, ns in BENCHES.items()}
    assert {ns: fleet[ns]["host"] for ns in BENCHES.values()} == hosts

    # a real browser on the console's host sees every tile (when chromium is installed)
    if CHROMIUM is not None:
        browser = net.run("console", [sys.executable, str(HERE / "lab_network.py"), "browser",
                                      "http://127.0.0.1:8326/", str(tmp_path), "3"], env)
        _, _, line = browser.wait_for(lambda line: line.startswith("tiles "), timeout=90)
        tiles = json.loads(line[len("tiles "):])
        assert {t["namespace"]: t["host"] for t in tiles} == hosts
        assert browser.proc.wait(30) == 0, browser.output

    instructor_actions(net, env, benches, probe)

    # the cable of h2 is cut: its bench is "lost" within 5 s, the others stay live
    index = len(probe.lines)
    cut_at = time.monotonic()
    net.link("h2", up=False)
    index, lost_at, line = probe.wait_for(
        lambda line: (f := fleet_answer(line)) is not None and
        f["/bench2"]["state"] == "lost", timeout=10, after=index)
    assert lost_at - cut_at <= 5.0, f"lost after {lost_at - cut_at:.1f} s"
    fleet = fleet_answer(line)
    assert fleet["/bench1"]["state"] == fleet["/bench3"]["state"] == "live"

    # meanwhile the cut bench controls on: samples go on, the controller's commands keep
    # coming (the driver's watchdog would hold 0 V after a few samples without one)
    h2 = benches["h2"]
    first, _, line = h2.wait_for(lambda line: line.startswith("bench "), timeout=5,
                                 after=len(h2.lines))
    before = bench_state(line)
    _, _, line = h2.wait_for(lambda line: (s := bench_state(line)) is not None and
                             s["samples"] >= before["samples"] + 20, timeout=15,
                             after=first + 1)
    during = [bench_state(text) for _, text in h2.lines[first:] if text.startswith("bench ")]
    assert not any(s["watchdog"] for s in during) and max(
        s["since_command"] for s in during) <= 2, during
    assert all(s["setpoint"] == 40.0 for s in during)

    # the cable is mended: "live" again within 15 s
    mended_at = time.monotonic()
    net.link("h2", up=True)
    _, live_at, line = probe.wait_for(
        lambda line: (f := fleet_answer(line)) is not None and
        f["/bench2"]["state"] == "live", timeout=20, after=index)
    assert live_at - mended_at <= 15.0, f"live again after {live_at - mended_at:.1f} s"
    print(f"\ncut: lost after {lost_at - cut_at:.1f} s; mended: live after "
          f"{live_at - mended_at:.1f} s")

    # everything stops cleanly (the benches' heaters at 0 V: the driver says so)
    for proc in [probe, console, *benches.values(), ds]:
        assert proc.stop() == 0, proc.output
    assert all("heater at 0 V" in b.output for b in benches.values())


# ---- the instructor's actions across hosts -----------------------------------------------
def post(net, env, kind: str, body: dict, token: str = INSTRUCTOR_TOKEN) -> tuple[int, dict]:
    """A control to the console from its own host: (HTTP status, answer)."""
    proc = net.run("console", [sys.executable, str(HERE / "lab_network.py"), "post",
                               f"http://127.0.0.1:8326/api/{kind}", token, json.dumps(body)],
                   env)
    _, _, line = proc.wait_for(lambda line: line.startswith("status "), timeout=60)
    status, _, answer = line[len("status "):].partition(" ")
    return int(status), json.loads(answer)


def states_from(proc, after: int) -> list[dict]:
    """The ``bench {json}`` lines of a bench's host from line ``after`` on."""
    return [bench_state(text) for _, text in proc.lines[after:] if text.startswith("bench ")]


def instructor_actions(net, env, benches: dict, probe) -> None:
    # beyond the loopback a control needs a token, and a student's steers only that bench
    status, answer = post(net, env, "setpoint", {"bench": "/bench1", "value": 43.0}, "-")
    assert status == 401 and not answer["ok"], answer
    status, answer = post(net, env, "setpoint", {"bench": "/bench1", "value": 43.0},
                          STUDENT_TOKEN)
    assert status == 403 and "/bench2" in answer["error"], answer

    # a setpoint for a group reaches exactly its benches' controllers, across the network
    group, other = ("h1", "h3"), "h2"
    marks = {host: len(proc.lines) for host, proc in benches.items()}
    status, answer = post(net, env, "setpoint", {"benches": ["/bench1", "/bench3"],
                                                 "value": 43.0})
    assert status == 200 and answer["ok"] and set(answer["results"]) == {"/bench1",
                                                                          "/bench3"}, answer
    for host in group:
        benches[host].wait_for(lambda line: (s := bench_state(line)) is not None and
                               s["setpoint"] == 43.0, timeout=15, after=marks[host])
    later = len(benches[other].lines)  # and the other bench, after that: still its own
    benches[other].wait_for(lambda line: line.startswith("bench "), timeout=5, after=later)
    assert {s["setpoint"] for s in states_from(benches[other], marks[other])} == {40.0}

    # heater off for all: every driver holds 0 V, and says so, until it is released
    marks = {host: len(proc.lines) for host, proc in benches.items()}
    status, answer = post(net, env, "heater_off", {"benches": "all", "hold": True})
    assert status == 200 and answer["ok"] and set(answer["results"]) == set(
        BENCHES.values()), answer
    held_from = {}
    for host, proc in benches.items():
        index, _, line = proc.wait_for(lambda line: (s := bench_state(line)) is not None and
                                       s["held"] and s["applied"] == 0.0, timeout=10,
                                       after=marks[host])
        held_from[host] = (index, bench_state(line)["samples"])
    fleet_held = len(probe.lines)
    _, _, line = probe.wait_for(lambda line: (f := fleet_answer(line)) is not None and all(
        b["held"] for b in f.values()), timeout=10, after=fleet_held)
    for b in fleet_answer(line).values():  # the drivers' own status, as the console shows it
        assert b["held_by"] and b["health"].startswith("holding 0 V: held by"), b
    for host, proc in benches.items():  # two seconds of samples later, still held, at 0 V
        index, samples = held_from[host]
        proc.wait_for(lambda line, n=samples: (s := bench_state(line)) is not None and
                      s["samples"] >= n + 20, timeout=15, after=index)
        held = states_from(proc, index)
        assert all(s["held"] and s["applied"] == 0.0 for s in held), held
        assert max(s["since_command"] for s in held) <= 2, held  # its controller goes on

    # released: every bench heats again
    marks = {host: len(proc.lines) for host, proc in benches.items()}
    status, answer = post(net, env, "heater_off", {"benches": "all", "hold": False})
    assert status == 200 and answer["ok"], answer
    for host, proc in benches.items():
        proc.wait_for(lambda line: (s := bench_state(line)) is not None and
                      not s["held"] and s["applied"] > 0.0, timeout=15, after=marks[host])


# ---- the controller on another host than its driver --------------------------------------
def driver_record(proc, after: int = 0) -> list[dict]:
    """The driver's own per-sample record (``sample {json}`` lines of its host) from line
    ``after`` on."""
    return [json.loads(text[len("sample "):]) for _, text in proc.lines[after:]
            if text.startswith("sample ")]


@pytest.fixture
def split_bench(tmp_path):
    """One bench split over two hosts: the driver and calibration on ``drv`` (the calibration
    beside the DAQ whose voltage it converts: the driver's temperature cross-check and the
    bench's temperature do not depend on the cable, only the commands do), switching_pi on
    ``ctl``; the discovery server on ``ds``."""
    net = LabNetwork(f"pw{os.getpid() % 100000}")
    try:
        server = net.add_host("ds", 2)
        net.add_host("drv", 31)
        net.add_host("ctl", 32)
        env = {**os.environ, "ROS_DOMAIN_ID": "43", "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
               "ROS_DISCOVERY_SERVER": f"{server}:{SERVER_PORT}", "PYTHONUNBUFFERED": "1",
               "ROS_LOG_DIR": str(tmp_path / "log"), "RCUTILS_COLORIZED_OUTPUT": "0"}
        env.pop("ROS_SUPER_CLIENT", None)
        yield net, env
    finally:
        net.close()


def test_a_cut_cable_to_the_controller_puts_the_heater_at_0_V_through_the_watchdog(
        split_bench):
    """The promise in the driver's own terms: the first sample at 0 V is the
    ``command_timeout_samples``-th without a command (3 samples of 0.1 s: 0.3 s), read from the
    driver's record on its own host, not from the test's clock. While the cable is cut and
    after it is mended, every sample with no fresh command holds 0 V; then control resumes."""
    net, env = split_bench
    ds = net.run("ds", [str(BIN / "discovery_server"), "-i", "0", "-l", net.hosts["ds"],
                        "-p", str(SERVER_PORT)], env)
    ds.wait_for(lambda line: "Server is running" in line, timeout=30)
    bench = [sys.executable, str(HERE / "lab_network.py"), "bench", "/bench1"]
    drv = net.run("drv", [*bench, "driver"], env)
    ctl = net.run("ctl", [*bench, "controller"], env)
    _, _, line = drv.wait_for(lambda line: line.startswith("driver "), timeout=60)
    config = json.loads(line[len("driver "):])
    timeout = config["command_timeout_samples"]
    assert (config["sample_time"], timeout) == (0.1, 3)  # the promise: 0.3 s

    def controlled(n):  # n samples in a row, each answered by a command, the heater on
        def seen(_line):
            rec = driver_record(drv)[-n:]
            return len(rec) == n and all(r["since_command"] < timeout and not r["watchdog"]
                                         and r["applied"] > 0.0 for r in rec)
        return seen

    # across the cable the loop runs: commands from ctl answer the driver's samples
    drv.wait_for(controlled(20), timeout=120)

    # the controller's cable is cut
    cut, before = len(drv.lines), len(driver_record(drv))
    net.link("ctl", up=False)
    drv.wait_for(lambda _: sum(r["watchdog"] for r in driver_record(drv, cut)) >= 30,
                 timeout=30, after=cut)
    mend = len(drv.lines)
    record = driver_record(drv)
    first_off = next(i for i in range(before, len(record)) if record[i]["watchdog"])
    off, lead = record[first_off], record[first_off - (timeout - 1):first_off + 1]
    assert off["since_command"] == timeout and off["applied"] == 0.0, lead
    # the samples before it still held the last command: it is the timeout-th without one
    assert [r["since_command"] for r in lead] == list(range(1, timeout + 1)), lead
    assert all(r["applied"] > 0.0 for r in lead[:-1]), lead
    assert "heater held at 0 V" in drv.output

    # the cable is mended: no command, no heat; the first fresh command, control again
    net.link("ctl", up=True)
    drv.wait_for(controlled(20), timeout=60, after=mend)
    record = driver_record(drv)
    idle = [r for r in record[before:] if r["since_command"] >= timeout]
    assert idle and all(r["watchdog"] and r["applied"] == 0.0 for r in idle)
    back = next(i for i, r in enumerate(record) if i > first_off and not r["watchdog"])
    assert all(r["watchdog"] for r in record[first_off:back])
    assert "actuator_command is back" in drv.output
    print(f"\nwatchdog: 0 V at sample {off['since_command']} without a command "
          f"({off['since_command'] * config['sample_time']:.1f} s); "
          f"{back - first_off} samples at 0 V; control resumed at sample "
          f"{record[back]['sample']}")

    for proc in [ctl, drv, ds]:
        assert proc.stop() == 0, proc.output
    assert "heater at 0 V" in drv.output
