"""A teaching lab across hosts over DDS, in CI: network namespaces stand in for the PCs.

Three benches, each on a host of its own (driver, calibration and switching_pi in one
process, real time), a Fast DDS Discovery Server (``discovery_server``) on a fourth host and
the ``console`` on a fifth, all on one bridge with no uplink (10.241.0.0/24, inside the
test's namespaces only; nothing is sent anywhere else). The console, a super client by
itself, lists all three in ``/api/fleet`` with the host each driver says it runs on; a cut
cable turns that bench ``"lost"`` within 5 s and ``"live"`` again within 15 s of its
return, and while it is cut the bench goes on controlling (its loop is local: no watchdog,
the commands keep coming). Chromium on the console's host sees every tile (where chromium is
installed). Skipped without root or ``ip netns``.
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
    console = net.run("console", [str(BIN / "console"), "--port", "8326", "--runs-dir",
                                  str(tmp_path / "runs")], env)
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

    # the cable of h2 is cut: its bench is "lost" within 5 s, the others stay live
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
