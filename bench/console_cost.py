"""What the operator console costs: CPU of the ``console`` process with one browser at 10 Hz.

Three processes, as on a bench PC: a real-time simulated bench (driver at 10 Hz on wall time,
calibration, switching_pi, a repeating setpoint profile; this script as ``--bench-worker``),
the ``console`` executable (its own process, found the bench by DDS discovery on this
machine), and one headless Chromium (Debian's) watching the page; without chromium a plain
WebSocket client stands in, and the output says so. The console's CPU time is read from
/proc/<pid>/stat over each phase: idle (nobody watching), then one viewer. The page's own
sample-to-screen latency is read at the end. Goal: <= 5 % of one core with one browser.

    .venv/bin/python bench/console_cost.py [--quick] [--seconds S]
"""

from __future__ import annotations

import argparse
import json
import os
import random
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C

sys.path.insert(0, str(C.REPO / "test"))
TICK = os.sysconf("SC_CLK_TCK")
GOAL_PCT = 5.0


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime + stime


def family_cpu_seconds(pid: int) -> float:
    """CPU seconds of a process and all its descendants (Chromium's renderer, GPU, ...)."""
    children: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(d.name))
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            total += cpu_seconds(p)
        except OSError:
            continue
        todo += children.get(p, [])
    return total


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def bench_worker(seconds: float) -> int:
    """The bench: real time, discoverable on this machine, for ``seconds``."""
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph

    with InProcessGraph(domain_id=int(os.environ["ROS_DOMAIN_ID"]), isolated=False) as g:
        g.add(DriverNode, use_sim_time=False, parameters={"lockstep": False})
        g.add(CalibrationNode, use_sim_time=False)
        g.add(ControllerNode, use_sim_time=False)
        g.add(SetpointProfileNode, SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0), [30.0]),
              use_sim_time=False, parameters={"repeat": True})
        print("ready", flush=True)
        g.spin_for(seconds)
    return 0


def measure(pid: int, seconds: float) -> dict:
    c0, t0 = cpu_seconds(pid), time.monotonic()
    time.sleep(seconds)
    c1, t1 = cpu_seconds(pid), time.monotonic()
    return {"cpu_pct": 100.0 * (c1 - c0) / (t1 - t0), "seconds": round(t1 - t0, 1),
            "rss_mb": round(rss_mb(pid), 1)}


def wait_for_console(url: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url + "api/state?bench=/", timeout=5) as r:
                if json.loads(r.read())["readouts"]["temperature"] is not None:
                    return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.5)
    raise TimeoutError("the console did not see the bench within 60 s")


def start_viewer(url: str, tmp: Path):
    """A headless Chromium on the page, or (without chromium) a WebSocket client process."""
    from cdp_browser import CHROMIUM, HeadlessChromium
    if CHROMIUM:
        browser = HeadlessChromium(tmp / "profile")
        browser.open(url)
        return "headless chromium", browser, browser.proc.pid
    code = ("import asyncio, aiohttp\nasync def m():\n async with aiohttp.ClientSession() as s:\n"
            f"  async with s.ws_connect('{url.replace('http', 'ws')}ws') as ws:\n"
            "   async for _ in ws: pass\nasyncio.run(m())")
    proc = subprocess.Popen([sys.executable, "-c", code])
    return "plain WebSocket client (no chromium)", proc, proc.pid


def page_latency(viewer) -> dict | None:
    if not hasattr(viewer, "evaluate"):
        return None
    lat = sorted(viewer.evaluate("window.pt326.latencies"))
    if not lat:
        return None
    return {"frames": len(lat), "median_ms": round(1e3 * statistics.median(lat), 1),
            "p95_ms": round(1e3 * lat[int(0.95 * (len(lat) - 1))], 1),
            "max_ms": round(1e3 * lat[-1], 1)}


def run(quick: bool = False, seconds: float | None = None) -> dict:
    seconds = seconds or (15.0 if quick else 60.0)
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(102, 200)),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    procs, viewer = [], None
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        try:
            bench = subprocess.Popen([sys.executable, __file__, "--bench-worker",
                                      str(3 * seconds + 120)], env=env, stdout=subprocess.PIPE,
                                     text=True)
            procs.append(bench)
            assert bench.stdout.readline().strip() == "ready"
            console = subprocess.Popen([str(Path(sys.executable).with_name("console")),
                                        "--port", str(port), "--runs-dir", str(tmp / "runs"),
                                        "--ros-args", "--log-level", "warn"], env=env,
                                       stdout=subprocess.DEVNULL)
            procs.append(console)
            wait_for_console(url)
            time.sleep(2.0)  # past the start-up
            idle = measure(console.pid, seconds)
            kind, viewer, viewer_pid = start_viewer(url, tmp)
            time.sleep(2.0)
            c0 = family_cpu_seconds(viewer_pid)
            watched = measure(console.pid, seconds)
            watched["viewer_cpu_pct"] = round(100.0 * (family_cpu_seconds(viewer_pid) - c0) /
                                              watched["seconds"], 1)
            latency = page_latency(viewer)
        finally:
            if viewer is not None:
                viewer.close() if hasattr(viewer, "close") else viewer.terminate()
            for p in reversed(procs):
                p.terminate()
                try:
                    p.wait(20)
                except subprocess.TimeoutExpired:
                    p.kill()
    return report(idle, watched, kind, latency, seconds, quick)


def report(idle, watched, kind, latency, seconds, quick) -> dict:
    m = C.machine()
    md = [f"One real-time bench at 10 Hz in its own process, the `console` in its own, "
          f"{seconds:.0f} s per phase{' (--quick)' if quick else ''}; the viewer: {kind}.", "",
          "| phase | console CPU (% of one core) | console RSS (MB) | viewer CPU (%, all its "
          "processes) |",
          "|---|---|---|---|",
          f"| nobody watching | {idle['cpu_pct']:.1f} | {idle['rss_mb']:.0f} | – |",
          f"| one viewer | {watched['cpu_pct']:.1f} | {watched['rss_mb']:.0f} | "
          f"{watched['viewer_cpu_pct']:.1f} |", "",
          f"Goal: ≤ {GOAL_PCT:.0f} % of a core with one browser: "
          f"{'met' if watched['cpu_pct'] <= GOAL_PCT else 'NOT met'}."]
    if latency:
        md.append(f"Sample-to-screen latency measured by the page over the phase: median "
                  f"{latency['median_ms']} ms, p95 {latency['p95_ms']} ms, max "
                  f"{latency['max_ms']} ms ({latency['frames']} frames; goal ≤ 200 ms).")
    md += ["", C.LOAD_NOTE, "", C.machine_line(m)]
    return {"name": "console_cost", "machine": m, "quick": quick, "idle": idle,
            "watched": watched, "viewer": kind, "latency": latency, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="15 s per phase instead of 60 s")
    p.add_argument("--seconds", type=float, default=None, help="seconds per phase")
    p.add_argument("--bench-worker", type=float, default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.bench_worker is not None:
        return bench_worker(args.bench_worker)
    print(run(args.quick, args.seconds)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
