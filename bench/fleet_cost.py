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
                                         [--seconds 30] [--profile 20]
    .venv/bin/python bench/run_all.py --only fleet_cost --update   # its RESULTS.md section

``--profile S`` also samples the console's threads with py-spy (``pip install py-spy``; needs
ptrace rights) for S seconds while the viewers watch and prints where its CPU goes: the
functions most often on top of a stack (own time) and on a stack at all (inclusive).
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
from console_cost import TICK, cpu_seconds, family_cpu_seconds, free_port, rss_mb

import _common as C

sys.path.insert(0, str(C.REPO / "test"))
CPU_GOAL_PCT, P95_GOAL_MS = 10.0, 300.0


def lab_worker(namespaces: list[str], seconds: float, soak: bool = False) -> int:
    """Some of the lab's benches in one process, real time, discoverable on this machine.

    ``soak``: no sample before every bench's temperature has a subscriber (the console), so
    the console can see every sample the drivers take; after ``seconds`` the drivers stop
    (heater at 0 V, no further sample), the graph spins on for 3 s (the last samples
    delivered) and the drivers' sample counters are printed as ``counts {json}``, and the
    stamps of the temperatures the calibrations published as ``stamps {json}`` (which samples
    the console should have: those from its first one on)."""
    import rclpy.logging

    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import InProcessGraph
    from pt326_driver.ros.topics import TEMPERATURE

    drivers, calibrations = {}, {}
    with InProcessGraph(domain_id=int(os.environ["ROS_DOMAIN_ID"]), isolated=False) as g:
        for k, ns in enumerate(namespaces):
            g.namespace = ns
            drivers[ns] = g.add(DriverNode, use_sim_time=False, parameters={"lockstep": False})
            calibrations[ns] = g.add(CalibrationNode, use_sim_time=False)
            g.add(ControllerNode, use_sim_time=False)
            steps = (35.0 + k % 5, 45.0, 50.0 - k % 4, 40.0)  # the benches not in step
            g.add(SetpointProfileNode, SetpointProfile.from_steps(steps, [30.0]),
                  use_sim_time=False, parameters={"repeat": True})
            for node in ("driver", "calibration", "switching_pi", "setpoint_profile"):
                rclpy.logging.set_logger_level(f"{ns.strip('/')}.{node}",
                                               rclpy.logging.LoggingSeverity.ERROR)
        print("ready", flush=True)
        if not soak:
            g.spin_for(seconds)
            return 0
        stamps: dict[str, list[float]] = {ns: [] for ns in namespaces}

        def counted(ns, publish):
            def publish_and_count(msg):
                stamps[ns].append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                publish(msg)
            return publish_and_count

        for ns, c in calibrations.items():
            c._pub.publish = counted(ns, c._pub.publish)
        while not all(c.count_subscribers(TEMPERATURE.name) > 0 for c in calibrations.values()):
            time.sleep(0.2)  # discovery runs without spinning; no sample is taken meanwhile
        print("started", flush=True)
        g.spin_for(seconds)
        for driver in drivers.values():
            driver.loop.shutdown()
        g.spin_for(3.0)
        print("stamps " + json.dumps(stamps), flush=True)
        print("counts " + json.dumps({ns: d.loop.samples for ns, d in drivers.items()}),
              flush=True)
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


THREAD_GROUPS = ("executor", "web server", "Fast DDS")


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds of the console's threads by what they do: the main thread spins the ROS
    executor (every callback and message conversion), Fast DDS names its own (``dds.*``),
    the others are the web server's (aiohttp's loop and its helpers)."""
    out = dict.fromkeys(THREAD_GROUPS, 0.0)
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            comm = (task / "comm").read_text().strip()
            fields = (task / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # a thread that ended
        group = ("executor" if task.name == str(pid) else
                 "Fast DDS" if comm.startswith("dds.") else "web server")
        out[group] += (int(fields[11]) + int(fields[12])) / TICK
    return out


def measure(pid: int, seconds: float) -> dict:
    c0, t0, th0 = cpu_seconds(pid), time.monotonic(), thread_cpu(pid)
    time.sleep(seconds)
    c1, t1, th1 = cpu_seconds(pid), time.monotonic(), thread_cpu(pid)
    return {"cpu_pct": round(100.0 * (c1 - c0) / (t1 - t0), 1), "seconds": round(t1 - t0, 1),
            "rss_mb": round(rss_mb(pid), 1),
            "threads_pct": {g: round(100.0 * (th1[g] - th0[g]) / (t1 - t0), 1)
                            for g in THREAD_GROUPS}}


def run(quick: bool = False) -> dict:
    """bench/run_all.py's entry: the issue's lab (30 benches, 2 processes, 3 viewers)."""
    return fleet_run(30, 2, 3, 15.0 if quick else 30.0)


def load_average() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def profile(pid: int, seconds: float, out: Path, top: int = 15) -> str:
    """Where the console's CPU goes: py-spy's samples of all its threads (idle ones left out;
    native frames too: rclpy's and Fast DDS's C++; after the measured phases, as py-spy stops
    the process for each sample) over ``seconds``, as a markdown table of the functions most
    often on top of a stack (own) and anywhere on it (inclusive)."""
    spy = Path(sys.executable).with_name("py-spy")
    if not spy.exists():
        return "(no profile: `.venv/bin/pip install py-spy`)"
    raw = out / "console.pyspy"
    done = subprocess.run([str(spy), "record", "-p", str(pid), "-d", str(int(seconds)),
                           "-r", "100", "-f", "raw", "-o", str(raw), "--native"],
                          capture_output=True, text=True)
    if done.returncode != 0 or not raw.exists():
        return f"(no profile: py-spy: {done.stderr.strip()[-300:]})"
    own, inclusive, total = {}, {}, 0
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        frames = [f.rsplit(" (", 1) for f in stack.split(";")[1:]]  # the thread's name first
        names = [(f"{f[0]} ({f[1].rstrip(')').rsplit('/', 1)[-1]})" if len(f) == 2 else f[0])
                 [:100] for f in frames]
        if not names:
            continue
        n = int(count)
        total += n
        own[names[-1]] = own.get(names[-1], 0) + n
        for name in set(names):
            inclusive[name] = inclusive.get(name, 0) + n
    rows = ["| function (file:line) | own % | inclusive % |", "|---|---|---|"]
    for name, n in sorted(own.items(), key=lambda kv: -kv[1])[:top]:
        rows.append(f"| `{name}` | {100 * n / total:.1f} | {100 * inclusive[name] / total:.1f} |")
    rows += ["", "| most inclusive | % |", "|---|---|"]
    for name, n in sorted(inclusive.items(), key=lambda kv: -kv[1])[:top]:
        rows.append(f"| `{name}` | {100 * n / total:.1f} |")
    return f"{total} busy samples of the console's threads at 100 Hz:\n\n" + "\n".join(rows)


def fleet_run(benches: int, processes: int, viewers: int, seconds: float,
              profile_s: float = 0.0) -> dict:
    from cdp_browser import CHROMIUM, HeadlessChromium

    if viewers and CHROMIUM is None:
        raise SystemExit("error: the viewers are headless chromium: apt-get install chromium")
    env = {**os.environ, "ROS_DOMAIN_ID": str(random.randint(102, 200)),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    names = [f"/bench{k + 1}" for k in range(benches)]
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    procs, pages, where = [], [], None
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
            idle["load"] = load_average()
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
            watched["load"] = load_average()
            watched["viewers_cpu_pct"] = round(100.0 * (sum(
                family_cpu_seconds(p.proc.pid) for p in pages) - c0) / watched["seconds"], 1)
            lat = sorted(x for p in pages for x in p.evaluate("window.pt326fleet.latencies"))
            live = sum(b["state"] == "live" for b in fleet(url))
            where = profile(console.pid, profile_s, tmp) if profile_s > 0 else None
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
    result = report(benches, processes, viewers, seconds, idle, watched, latency, live)
    if where:
        result["profile"] = where
        result["markdown"] += "\n\nWhere the console's CPU goes (py-spy):\n\n" + where
    return result


def threads(phase: dict) -> str:
    return " / ".join(f"{phase['threads_pct'][g]:.1f}" for g in THREAD_GROUPS)


def report(benches, processes, viewers, seconds, idle, watched, latency, live) -> dict:
    m = C.machine()
    md = [f"{benches} real-time simulated benches at 10 Hz in {processes} processes, the "
          f"`console` in its own, {viewers} headless chromium on the fleet page; {seconds:.0f} s "
          "per phase.", "",
          "| phase | console CPU (% of one core) | of which executor / web server / Fast DDS "
          "threads | console RSS (MB) | viewers' CPU (%, all their processes) | load average "
          "after (1, 5, 15 min) |", "|---|---|---|---|---|---|",
          f"| nobody watching | {idle['cpu_pct']:.1f} | {threads(idle)} | "
          f"{idle['rss_mb']:.0f} | – | {idle['load']} |",
          f"| {viewers} viewers | {watched['cpu_pct']:.1f} | {threads(watched)} | "
          f"{watched['rss_mb']:.0f} | {watched.get('viewers_cpu_pct', 0.0):.1f} | "
          f"{watched['load']} |", "",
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
    soak = C.BENCH_DIR / "fleet_soak.md"
    if soak.is_file():
        md += ["", "### The soak (`bench/fleet_soak.py --write`, its last run)", "",
               soak.read_text().strip()]
    return {"name": "fleet_cost", "machine": m, "idle": idle, "watched": watched,
            "latency": latency, "live": live, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--benches", type=int, default=30)
    p.add_argument("--processes", type=int, default=2)
    p.add_argument("--viewers", type=int, default=3)
    p.add_argument("--seconds", type=float, default=30.0, help="seconds per phase")
    p.add_argument("--profile", type=float, default=0.0, metavar="S",
                   help="also sample the console with py-spy for S seconds (viewers watching)")
    p.add_argument("--lab-worker", nargs=2, default=None, help=argparse.SUPPRESS)
    p.add_argument("--soak", action="store_true", help=argparse.SUPPRESS)  # with --lab-worker
    args = p.parse_args(argv)
    if args.lab_worker is not None:
        return lab_worker(args.lab_worker[0].split(","), float(args.lab_worker[1]), args.soak)
    if not (args.benches >= 1 and 1 <= args.processes <= args.benches and args.viewers >= 0
            and args.seconds > 0):
        p.error("need benches >= 1, 1 <= processes <= benches, viewers >= 0, seconds > 0")
    print(fleet_run(args.benches, args.processes, args.viewers, args.seconds,
                    args.profile)["markdown"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
