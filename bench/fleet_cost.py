"""What the fleet page costs: one console watching a lab of simulated benches, with browsers.

N real-time simulated benches (driver at 10 Hz on wall time, calibration, switching_pi, a
repeating setpoint profile, each in its namespace ``/benchK``) spread over P worker processes
(this script as ``--lab-worker``; the benches of one process share one graph, as in
bench/_scale_bench.py), the ``console`` executable in its own process (it finds them by DDS
discovery on this machine), then V headless Chromiums (Debian's) on the fleet page. The
console's CPU time is read from /proc over each phase (nobody watching, then V viewers); each
page's sample-to-tile latency (``window.pt326fleet.latencies``: the newest sparkline point's
stamp, wall time, to the frame after it was drawn) is read at the end. The issue's goals: the
console ≤ 10 % of a core with 3 browsers, p95 ≤ 300 ms.

    .venv/bin/python bench/fleet_cost.py [--benches 30] [--processes 2] [--viewers 3]
                                         [--seconds 30]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from console_cost import cpu_seconds, family_cpu_seconds, free_port, rss_mb

import _common as C

sys.path.insert(0, str(C.REPO / "test"))
CPU_GOAL_PCT, P95_GOAL_MS = 10.0, 300.0


def lab_worker(namespaces: list[str], seconds: float) -> int:
    """Some of the lab's benches in one process, real time, discoverable on this machine."""
    import rclpy.logging

    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    with InProcessGraph(domain_id=int(os.environ["ROS_DOMAIN_ID"]), isolated=False) as g:
        for k, ns in enumerate(namespaces):
            g.namespace = ns
            g.add(DriverNode, use_sim_time=False, parameters={"lockstep": False})
            g.add(CalibrationNode, use_sim_time=False)
            g.add(ControllerNode, use_sim_time=False)
            steps = (35.0 + k % 5, 45.0, 50.0 - k % 4, 40.0)  # the benches not in step
            g.add(SetpointProfileNode, SetpointProfile.from_steps(steps, [30.0]),
                  use_sim_time=False, parameters={"repeat": True})
            for node in ("driver", "calibration", "switching_pi", "setpoint_profile"):
                rclpy.logging.set_logger_level(f"{ns.strip('/')}.{node}",
                                               rclpy.logging.LoggingSeverity.ERROR)
        print("ready", flush=True)
        g.spin_for(seconds)
    return 0


def fleet(url: str) -> list[dict]:
    with urllib.request.urlopen(url + "api/fleet", timeout=10) as r:
        return json.loads(r.read())["benches"]


def wait_for_lab(url: str, n: int, timeout: float = 180.0) -> None:
    deadline = time.monotonic() + timeout
    last = []
    while time.monotonic() < deadline:
        try:
            last = fleet(url)
            if len(last) == n and all(b["state"] == "live" for b in last):
                return
        except OSError:
            pass
        time.sleep(0.5)
    raise TimeoutError(f"the console did not see {n} live benches within {timeout:.0f} s "
                       f"(saw {sum(b['state'] == 'live' for b in last)} of {len(last)})")


def measure(pid: int, seconds: float) -> dict:
    c0, t0 = cpu_seconds(pid), time.monotonic()
    time.sleep(seconds)
    c1, t1 = cpu_seconds(pid), time.monotonic()
    return {"cpu_pct": round(100.0 * (c1 - c0) / (t1 - t0), 1), "seconds": round(t1 - t0, 1),
            "rss_mb": round(rss_mb(pid), 1)}


def run(benches: int, processes: int, viewers: int, seconds: float) -> dict:
    from cdp_browser import CHROMIUM, HeadlessChromium

    if viewers and CHROMIUM is None:
        raise SystemExit("error: the viewers are headless chromium: apt-get install chromium")
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(102, 200)),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    names = [f"/bench{k + 1}" for k in range(benches)]
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    procs, pages = [], []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        try:
            for p in range(processes):
                share = names[p::processes]
                worker = subprocess.Popen([sys.executable, __file__, "--lab-worker",
                                           ",".join(share), str(3 * seconds + 300)], env=env,
                                          stdout=subprocess.PIPE, text=True)
                procs.append(worker)
            for worker in procs:
                assert worker.stdout.readline().strip() == "ready"
            console = subprocess.Popen([str(Path(sys.executable).with_name("console")),
                                        "--port", str(port), "--runs-dir", str(tmp / "runs"),
                                        "--ros-args", "--log-level", "warn"], env=env,
                                       stdout=subprocess.DEVNULL)
            procs.append(console)
            wait_for_lab(url, benches)
            time.sleep(2.0)  # past the start-up
            idle = measure(console.pid, seconds)
            for v in range(viewers):
                page = HeadlessChromium(tmp / f"profile{v}")
                pages.append(page)
                page.open(url)
                page.wait_for(f"document.querySelectorAll('.tile').length === {benches}", 60)
            time.sleep(2.0)
            c0 = sum(family_cpu_seconds(p.proc.pid) for p in pages)
            for page in pages:  # the latencies of the measured phase only
                page.evaluate("window.pt326fleet.latencies.length = 0")
            watched = measure(console.pid, seconds)
            watched["viewers_cpu_pct"] = round(100.0 * (sum(
                family_cpu_seconds(p.proc.pid) for p in pages) - c0) / watched["seconds"], 1)
            lat = sorted(x for p in pages for x in p.evaluate("window.pt326fleet.latencies"))
            live = sum(b["state"] == "live" for b in fleet(url))
        finally:
            for page in pages:
                page.close()
            for p in reversed(procs):
                p.terminate()
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
    latency = None if not lat else {
        "points": len(lat), "median_ms": round(1e3 * statistics.median(lat), 1),
        "p95_ms": round(1e3 * lat[int(0.95 * (len(lat) - 1))], 1),
        "max_ms": round(1e3 * lat[-1], 1)}
    return report(benches, processes, viewers, seconds, idle, watched, latency, live)


def report(benches, processes, viewers, seconds, idle, watched, latency, live) -> dict:
    m = C.machine()
    md = [f"{benches} real-time simulated benches at 10 Hz in {processes} processes, the "
          f"`console` in its own, {viewers} headless chromium on the fleet page; {seconds:.0f} s "
          "per phase.", "",
          "| phase | console CPU (% of one core) | console RSS (MB) | viewers' CPU (%, all "
          "their processes) |", "|---|---|---|---|",
          f"| nobody watching | {idle['cpu_pct']:.1f} | {idle['rss_mb']:.0f} | – |",
          f"| {viewers} viewers | {watched['cpu_pct']:.1f} | {watched['rss_mb']:.0f} | "
          f"{watched.get('viewers_cpu_pct', 0.0):.1f} |", "",
          f"Live benches at the end: {live} of {benches}. Goal: the console ≤ "
          f"{CPU_GOAL_PCT:.0f} % of a core with the viewers: "
          f"{'met' if watched['cpu_pct'] <= CPU_GOAL_PCT else 'NOT met'}."]
    if latency:
        met = "met" if latency["p95_ms"] <= P95_GOAL_MS else "NOT met"
        md.append(f"Sample-to-tile latency over the phase, all pages: median "
                  f"{latency['median_ms']} ms, p95 {latency['p95_ms']} ms, max "
                  f"{latency['max_ms']} ms ({latency['points']} points; goal p95 ≤ "
                  f"{P95_GOAL_MS:.0f} ms: {met}).")
    md += ["", C.LOAD_NOTE, "", C.machine_line(m)]
    return {"name": "fleet_cost", "machine": m, "idle": idle, "watched": watched,
            "latency": latency, "live": live, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--benches", type=int, default=30)
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--viewers", type=int, default=3)
    p.add_argument("--seconds", type=float, default=30.0, help="seconds per phase")
    p.add_argument("--lab-worker", nargs=2, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.lab_worker is not None:
        return lab_worker(args.lab_worker[0].split(","), float(args.lab_worker[1]))
    if not (args.benches >= 1 and 1 <= args.processes <= args.benches and args.viewers >= 0
            and args.seconds > 0):
        p.error("need benches >= 1, 1 <= processes <= benches, viewers >= 0, seconds > 0")
    print(run(args.benches, args.processes, args.viewers, args.seconds)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
