"""Scale: how many PT326 benches this machine runs in real time at 10 Hz.

What it measures
----------------
N benches, namespaces ``/bench1`` ... ``/benchN``; a bench = ``driver`` (simulated backend,
real time: its timer at Ts = 0.1 s on wall time; the instrumented subclass of
bench/_timed_driver.py) + ``calibration`` + ``switching_pi`` + ``setpoint_profile`` (see
bench/_scale_bench.py). Four layouts, each labelled by the executor that spins it (asked of
bench/_common.py ``make_graph(executor=...)``, which checks that the graph has it):

* ``one_process`` — **one process, SingleThreadedExecutor**: all N benches in one
  :class:`InProcessGraph` — one rclpy context (one DDS participant) and one executor spinning
  all 4N nodes (the graph's ``namespace`` is set before each bench is added);
* ``processes`` — **one process per bench, SingleThreadedExecutor**: bench/_scale_bench.py as
  a worker script, one bench each, its own InProcessGraph and executor;
* ``one_process_events`` — **one process, EventsExecutor**: as the first, on rclpy's
  ``rclpy.experimental.EventsExecutor`` (the project's default, ``pt326_driver/ros/executors.py``);
* ``spread`` — **P processes x N/P benches, EventsExecutor**: P worker processes (default one
  per CPU, ``os.cpu_count()``), the N benches dealt round-robin to them, each worker one
  InProcessGraph on the EventsExecutor with its share of the benches.

In the multi-process layouts all workers are started, each waits until its loops answer,
then all are told to go at the same moment and measure the same window.

Each N runs for a short window (``--duration``, default 15 s; quick 6 s) after the loops are
connected and answering. Definitions, per bench, over the window:

* **missed deadline**: (a) a *late* sample: its ``actuator_command`` had not reached the driver
  when the driver published the next sample (the command for sample k must be written before
  sample k + 1), answered later or never; or (b) a *skipped* sample: the driver's timer fell
  more than one period behind and rcl dropped a tick (a period between two ticks that spans
  k >= 2 sample times counts k - 1 skipped samples). Each miss has an interval: late =
  [sample out, next sample out], skipped = [tick, next tick].
* **machine stall**: one of the bare sleep loops below (one pinned to each CPU) woke more
  than 20 ms late; its interval [scheduled, woke]. A miss whose interval overlaps a stall
  happened while the whole machine was not running its processes on time
  (``time.perf_counter`` is CLOCK_MONOTONIC, one clock for all processes, so the intervals
  compare across processes).
* An N **passes** when no bench misses a deadline *outside* a machine stall. On this shared
  VM a bare sleep loop alone was seen to stall (tens of ms to over 100 ms) every few seconds,
  on one CPU even with the machine idle, which would otherwise fail N = 1; the misses
  inside stalls are still counted and shown, and the strict count (every miss) is in the
  table too, with the rate per 1000 samples.
* also reported: sample periods > 1.5 Ts, the largest deviation of a period from Ts, and the
  latency (sample published -> answer received; median and p99 pooled over the benches),
  twice: *outside stalls* (the samples whose interval [published, answered] overlaps a
  machine stall left out, as for the misses) and over *all* samples;
* **the machine's own noise** over the same window: bare 10 Hz sleep loops with no ROS, one
  process pinned to each CPU (bench/_sleep_baseline.py): their stalls and largest lateness;
* **CPU per bench**: process CPU time (all threads, DDS ones included) over the window,
  summed over the processes and divided by N, as % of one core; RSS per process (median and
  largest); the machine's total busy % from /proc/stat over the window and the load average
  as it started (other users' load included);
* **goal** (issue 13): the N passes, costs <= 3 % of a core per bench and has a latency p99
  outside stalls <= 2 ms.

N goes through 1, 10, 25, 50, 75, 100, 150, 200, ... and stops at the first N that misses a
deadline; the interval between the last passing and that N is then bisected (at most 3 more
runs) to find the largest passing N. The multi-process layouts also stop when the next N
would need more than half the available memory (RSS per bench of the runs so far). How the
cost grows: the exponent b of CPU_total ~ N^b, fitted (log-log least squares) over the runs
below saturation.

``--quick``: 6 s windows, N up to 25, 2 bisection steps.

    .venv/bin/python bench/scale.py [--quick] [--duration S] [--max-n N] [--only LAYOUT ...]
    .venv/bin/python bench/scale.py --only spread     # P processes x N/P benches only
"""

from __future__ import annotations

import argparse
import json
import math
import os
import selectors
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C
import _scale_bench as S
from _sleep_baseline import SleepBaseline

TS = 0.1
FULL_NS = (1, 10, 25, 50, 75, 100, 150, 200, 300, 400)
WORKER = Path(__file__).resolve().parent / "_scale_bench.py"


def _machine_busy():
    """(busy, total) jiffies of all CPUs from /proc/stat."""
    vals = [int(v) for v in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    idle = vals[3] + vals[4]
    return sum(vals) - idle, sum(vals)


def _busy_percent(a, b) -> float:
    return 100.0 * (b[0] - a[0]) / max(1, b[1] - a[1])


# ---- one process --------------------------------------------------------------------------
def run_one_process(n: int, duration: float, executor: str = "single") -> dict:
    t0 = time.perf_counter()
    with C.make_graph(executor=executor) as graph:
        load = C.load_average()
        namespaces = [f"/bench{i + 1}" for i in range(n)]
        S.quiet(namespaces)
        drivers = [S.build_bench(graph, ns) for ns in namespaces]
        built = time.perf_counter()
        S.wait_answering(graph, drivers, 30.0 + n)
        connected = time.perf_counter()
        baseline = SleepBaseline.start(TS)
        busy0 = _machine_busy()
        try:
            figures, cpu_s, wall_s = S.measure(graph, drivers, duration)
        finally:
            busy1 = _machine_busy()
            noise = baseline.stop()
        r = S.pool(figures, noise["stalls"])
        r.update(build_s=built - t0, connect_s=connected - built, cpu_s=cpu_s, wall_s=wall_s,
                 cpu_per_bench_percent=100 * cpu_s / wall_s / n,
                 cpu_total_percent=100 * cpu_s / wall_s, rss_mb=C.proc_rss_mb(os.getpid()),
                 processes=1, benches_per_process=[n], executor=[C.executor_name(graph)],
                 cpu_per_process_percent=[100 * cpu_s / wall_s],
                 machine_busy_percent=_busy_percent(busy0, busy1), load_average=load,
                 bare_sleep_loop={k: v for k, v in noise.items() if k != "stalls"})
        r.update(rss_max_mb=r["rss_mb"], rss_total_mb=r["rss_mb"])
    return r


# ---- separate processes -------------------------------------------------------------------
def _read_tagged(procs, tag: str, timeout: float) -> dict:
    """Read one line starting with ``tag`` from each process's stdout; {index: json}."""
    sel = selectors.DefaultSelector()
    for i, p in enumerate(procs):
        sel.register(p.stdout, selectors.EVENT_READ, i)
    got, deadline = {}, time.monotonic() + timeout
    try:
        while len(got) < len(procs):
            left = deadline - time.monotonic()
            if left <= 0:
                break
            for key, _ in sel.select(timeout=min(left, 1.0)):
                i = key.data
                line = procs[i].stdout.readline()
                if not line:  # the process ended
                    sel.unregister(key.fileobj)
                    got.setdefault(i, None)
                elif line.startswith(tag + " "):
                    got[i] = json.loads(line[len(tag) + 1:])
                    sel.unregister(key.fileobj)
    finally:
        sel.close()
    return got


def _stop_all(procs) -> None:
    for p in procs:  # our own children, each by its pid
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
    end = time.monotonic() + 20
    for p in procs:
        try:
            p.wait(timeout=max(0.1, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def groups_of(n: int, processes: int) -> list[list[str]]:
    """The namespaces /bench1 ... /benchN dealt round-robin to at most ``processes`` workers
    (no empty worker: N < processes gives N workers of one bench)."""
    k = max(1, min(n, processes))
    return [[f"/bench{i + 1}" for i in range(j, n, k)] for j in range(k)]


def run_workers(groups: list[list[str]], duration: float, executor: str) -> dict:
    """One worker process (bench/_scale_bench.py) per group of namespaces, each its own
    InProcessGraph on ``executor``; all started, each waits until its loops answer, then all
    are told to go at the same moment and measure the same window."""
    n = sum(len(g) for g in groups)
    t0 = time.perf_counter()
    procs, logs = [], []
    with tempfile.TemporaryDirectory(prefix="bench_scale_") as tmp:
        try:
            for i, group in enumerate(groups):
                log = open(Path(tmp) / f"worker{i + 1}.log", "w+")
                logs.append(log)
                procs.append(subprocess.Popen(
                    [sys.executable, str(WORKER), ",".join(group), str(duration), executor],
                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=log, text=True))
            ready = _read_tagged(procs, "ready", 60.0 + 3.0 * n)
            bad = [i for i in range(len(procs)) if not ready.get(i)]
            if bad:
                logs[bad[0]].flush()
                logs[bad[0]].seek(0)
                tail = logs[bad[0]].read()[-600:]
                raise RuntimeError(f"{len(bad)} of {len(procs)} worker processes did not get "
                                   f"ready (first: {groups[bad[0]][0]}...): {tail}")
            started = time.perf_counter()
            load = C.load_average()
            baseline = SleepBaseline.start(TS)
            busy0 = _machine_busy()
            try:
                for p in procs:
                    p.stdin.write("go\n")
                    p.stdin.flush()
                results = _read_tagged(procs, "result", duration + 60.0 + 0.2 * n)
            finally:
                busy1 = _machine_busy()
                noise = baseline.stop()
        finally:
            _stop_all(procs)
            for log in logs:
                log.close()
    workers = [results.get(i) for i in range(len(procs))]
    if any(w is None for w in workers):
        raise RuntimeError(f"{sum(w is None for w in workers)} of {len(procs)} worker "
                           "processes gave no result")
    r = S.pool([f for w in workers for f in w["benches"]], noise["stalls"])
    cpu = [w["cpu_s"] / w["wall_s"] for w in workers]
    rss = [w["rss_mb"] for w in workers]
    r.update(build_s=started - t0, connect_s=0.0, wall_s=C.median(w["wall_s"] for w in workers),
             processes=len(workers), benches_per_process=[len(g) for g in groups],
             executor=sorted({w["executor"] for w in workers}),
             cpu_per_bench_percent=100 * sum(cpu) / n, cpu_total_percent=100 * sum(cpu),
             cpu_per_process_percent=[100 * c for c in cpu],
             rss_mb=C.median(rss), rss_max_mb=max(rss), rss_total_mb=sum(rss),
             machine_busy_percent=_busy_percent(busy0, busy1), load_average=load,
             bare_sleep_loop={k: v for k, v in noise.items() if k != "stalls"})
    return r


def run_processes(n: int, duration: float, executor: str = "single") -> dict:
    """One process per bench."""
    return run_workers(groups_of(n, n), duration, executor)


def run_spread(n: int, duration: float, processes: int | None = None,
               executor: str = "events") -> dict:
    """The N benches spread over ``processes`` workers (default: one per CPU)."""
    return run_workers(groups_of(n, processes or os.cpu_count() or 1), duration, executor)


LAYOUTS = {"one_process": ("one process, SingleThreadedExecutor", run_one_process),
           "processes": ("one process per bench, SingleThreadedExecutor", run_processes),
           "one_process_events": ("one process, EventsExecutor",
                                  lambda n, d: run_one_process(n, d, executor="events")),
           "spread": ("{P} processes x N/{P} benches, EventsExecutor",
                      lambda n, d: run_spread(n, d, SPREAD_PROCESSES))}
#: the spread layout's worker processes (None: one per CPU); --processes
SPREAD_PROCESSES: int | None = None
#: issue 13's goals per bench, outside machine stalls
GOAL_CPU_PERCENT, GOAL_P99_MS = 3.0, 2.0


def _meets_goal(r: dict) -> bool:
    """No miss outside a machine stall, <= 3 % of a core per bench, p99 latency outside
    stalls <= 2 ms."""
    return (_passes(r) and r["cpu_per_bench_percent"] <= GOAL_CPU_PERCENT
            and r["latency_p99_outside_stall_ms"] <= GOAL_P99_MS)


def _passes(r: dict) -> bool:
    """No missed deadline except during a stall of the whole machine."""
    return r.get("error") is None and r["missed_outside_stall"] == 0


def _verdict(r: dict) -> str:
    if r["missed"] == 0:
        return "pass"
    return "pass (misses only in machine stalls)" if _passes(r) else "**missed**"


def _limit(s: dict) -> str:
    if s["largest_passing"] is None:
        return f"none (N = {s['first_failing']} already missed)"
    if s["first_failing"] is None:
        return (f">= {s['largest_passing']} (no N tried missed; limited by --max-n or "
                "memory)")
    return f"{s['largest_passing']} (first failing N: {s['first_failing']})"


def _growth_exponent(runs: dict, capacity_percent: float) -> float:
    """b in CPU_total ~ N^b over the runs below 90 % of the layout's CPU capacity."""
    pts = [(n, r["cpu_total_percent"]) for n, r in sorted(runs.items())
           if r.get("error") is None and r["cpu_total_percent"] < 0.9 * capacity_percent]
    if len(pts) < 2:
        return math.nan
    xs = [math.log(n) for n, _ in pts]
    ys = [math.log(c) for _, c in pts]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx else math.nan


def _label(layout: str) -> str:
    return LAYOUTS[layout][0].format(P=SPREAD_PROCESSES or os.cpu_count() or 1)


def sweep(layout: str, duration: float, ns, bisect_steps: int, max_n: int) -> dict:
    fn, label = LAYOUTS[layout][1], _label(layout)
    runs: dict[int, dict] = {}

    def one(n: int) -> dict:
        ok = {k: r for k, r in runs.items() if r.get("error") is None}
        if layout in ("processes", "spread") and ok:
            # one process per bench: the worst RSS per bench so far; spread over a few
            # processes: the largest run's (a process's fixed RSS is shared by its benches)
            largest = ok[max(ok)]
            per = (max(r["rss_total_mb"] / r["benches"] for r in ok.values())
                   if layout == "processes" else largest["rss_total_mb"] / largest["benches"])
            if per * n > 0.5 * C.mem_available_mb():
                return {"error": f"skipped: {n} benches x {per:.0f} MB RSS would need more "
                                 "than half the available memory"}
        print(f"   N = {n:4d} ...", end="", flush=True)
        try:
            r = fn(n, duration)
        except Exception as exc:
            r = {"error": f"{type(exc).__name__}: {exc}"}
            print(f" failed: {r['error'][:300]}")
            return r
        b = r["bare_sleep_loop"]
        print(f" {_verdict(r)}: missed {r['missed']} (late {r['late']}, skipped {r['skipped']}; "
              f"{r['missed_per_1000']:.1f} per 1000 samples; benches missing: "
              f"{r['benches_missing']}), of which during a machine stall "
              f"{r['missed_in_stall']}; periods > 1.5 Ts {r['periods_over_1_5_Ts']}"
              f", max period dev {r['period_max_dev_ms']:.1f} ms; latency outside stalls "
              f"median {r['latency_median_outside_stall_ms']:.2f} / p99 "
              f"{r['latency_p99_outside_stall_ms']:.2f} ms ({r['latency_samples_in_stall']} of "
              f"{r['latency_samples']} samples in a stall left out), all samples median "
              f"{r['latency_median_ms']:.2f} / p99 {r['latency_p99_ms']:.2f} / max "
              f"{r['latency_max_ms']:.1f} ms; {r['processes']} process(es) x "
              f"{_per_process(r)} benches, {'/'.join(r['executor'])}; CPU "
              f"{r['cpu_per_bench_percent']:.2f} %/bench ({r['cpu_total_percent']:.0f} % total), "
              f"RSS {r['rss_mb']:.0f} MB/process ({r['rss_total_mb']:.0f} MB total), "
              f"machine busy {r['machine_busy_percent']:.0f} %, load {r['load_average'][0]:.2f}; "
              f"bare sleep loops: stalls per CPU "
              f"{b['stalls_per_cpu']}, max lateness {b['max_lateness_ms']:.1f} ms; set-up "
              f"{r['build_s'] + r['connect_s']:.1f} s; goal "
              f"{'met' if _meets_goal(r) else 'not met'}", flush=True)
        return r

    last_pass, first_fail = None, None
    for n in ns:
        if n > max_n:
            break
        r = one(n)
        runs[n] = r
        if str(r.get("error", "")).startswith("skipped"):
            print(f"   N = {n}: {r['error']}")
            break
        if _passes(r):
            last_pass = n
        else:
            first_fail = n
            break
    lo, hi = last_pass, first_fail
    steps = 0
    while lo is not None and hi is not None and hi - lo > 1 and steps < bisect_steps:
        mid = (lo + hi) // 2
        r = one(mid)
        runs[mid] = r
        steps += 1
        if _passes(r):
            lo = mid
        else:
            hi = mid
    capacity = 100.0 * (1 if layout.startswith("one_process") else (os.cpu_count() or 1))
    goal = [n for n, r in sorted(runs.items()) if r.get("error") is None and _meets_goal(r)]
    return {"label": label, "runs": runs, "largest_passing": lo, "first_failing": hi,
            "growth_exponent": _growth_exponent(runs, capacity),
            "goal_met_at": goal}


def _per_process(r: dict) -> str:
    """'25' or '12-13': benches per process."""
    lo, hi = min(r["benches_per_process"]), max(r["benches_per_process"])
    return f"{lo}" if lo == hi else f"{lo}-{hi}"


def run(quick: bool = False, duration: float | None = None, max_n: int | None = None,
        only: list[str] | str | None = None, ns: list[int] | None = None) -> dict:
    m = C.print_header("scale: N benches in real time at 10 Hz", quick)
    duration = duration or (6.0 if quick else 15.0)
    max_n = max_n or (25 if quick else 10_000)
    bisect_steps = 0 if ns else (2 if quick else 3)
    ns = tuple(ns or FULL_NS)
    only = [only] if isinstance(only, str) else only
    print(f"window {duration:.0f} s per N after the loops answer; N in "
          f"{[n for n in ns if n <= max_n]}, stopping at the first N that misses a deadline")
    results = {}
    for key in LAYOUTS:
        if only and key not in only:
            continue
        print(f"-- {_label(key)}")
        results[key] = s = sweep(key, duration, ns, bisect_steps, max_n)
        print(f"   largest N with no missed deadline: {_limit(s)}; CPU_total ~ N^"
              f"{s['growth_exponent']:.2f} below saturation; goal met at N = "
              f"{s['goal_met_at'] or 'none'}", flush=True)
    la = ", ".join(f"{v:.2f}" for v in C.load_average())
    print(f"load average at the end: {la}")

    cpus = SPREAD_PROCESSES or os.cpu_count() or 1
    md = [f"Real time at Ts = {TS} s; window {duration:.0f} s per N after every loop answers. "
          "A bench = driver (simulated) + calibration + switching_pi + setpoint_profile, "
          "namespace `/benchK`. Layouts, each labelled by the executor that spins it: "
          "*one process, SingleThreadedExecutor*: one InProcessGraph, one DDS participant, "
          "one executor for all 4N nodes; *one process per bench*: one InProcessGraph and "
          "executor per process, all measuring the same window; *one process, "
          "EventsExecutor*: the first layout on rclpy's experimental `EventsExecutor`; "
          f"*{cpus} processes x N/{cpus} benches, EventsExecutor*: the benches dealt "
          f"round-robin to {cpus} worker processes"
          f"{' (one per CPU)' if cpus == os.cpu_count() else ''}, each an InProcessGraph on "
          "the EventsExecutor with its share of the benches, started and told to go together.",
          "",
          "**Missed deadline** = a sample whose command had not reached the driver when it "
          "published the next sample (late), or a sample the driver's timer skipped (fell more "
          "than one period behind). *Machine stall*: one of the bare sleep loops (below) woke "
          "> 20 ms late; a miss whose interval overlaps one is counted as *in a machine stall*. "
          "An N "
          "**passes** when no miss falls outside a machine stall (the strict count is shown "
          "too). *Latency* = sample published -> its command received by the driver, pooled "
          "over the benches; *outside stalls* leaves out the samples whose interval "
          "[published, answered] overlaps a machine stall (as the misses are counted), *all* "
          "takes every sample. *Goal* (issue 13): passes, CPU per bench <= "
          f"{GOAL_CPU_PERCENT:g} % of a core and latency p99 outside stalls <= "
          f"{GOAL_P99_MS:g} ms. *Bare sleep loops*: a 10 Hz `time.sleep` loop with no ROS "
          "pinned to each CPU, same window: the machine's own wake-up noise. CPU: % of one "
          "core (process CPU time, all threads, over the window; per bench = the processes' "
          "sum / N). *Load*: the 1-minute load average as the window started (other users "
          "included).", ""]
    header = ["layout", "N", "processes x benches", "result", "goal",
              "missed (late + skipped)", "of which in a machine stall",
              "missed per 1000 samples", "periods > 1.5 Ts", "max period dev (ms)",
              "latency outside stalls median / p99 (ms)", "latency all median / p99 / max (ms)",
              "CPU per bench (%)", "CPU total (%)", "machine busy (%)", "load",
              "bare sleep loops: stalls / max lateness (ms)", "RSS per process (MB)"]
    rows = []
    for s in results.values():
        for n, r in sorted(s["runs"].items()):
            if r.get("error"):
                rows.append([s["label"], n, "-", r["error"][:120]] + ["-"] * (len(header) - 4))
                continue
            b = r["bare_sleep_loop"]
            rss = (f"{r['rss_mb']:.0f}" if r["processes"] == 1 or r["rss_max_mb"] - r["rss_mb"]
                   < 5 else f"{r['rss_mb']:.0f} (max {r['rss_max_mb']:.0f})")
            rows.append([s["label"], n, f"{r['processes']} x {_per_process(r)}", _verdict(r),
                         "met" if _meets_goal(r) else "no",
                         f"{r['missed']} ({r['late']} + {r['skipped']})", r["missed_in_stall"],
                         f"{r['missed_per_1000']:.1f}", r["periods_over_1_5_Ts"],
                         f"{r['period_max_dev_ms']:.1f}",
                         f"{r['latency_median_outside_stall_ms']:.2f} / "
                         f"{r['latency_p99_outside_stall_ms']:.2f}",
                         f"{r['latency_median_ms']:.2f} / {r['latency_p99_ms']:.2f} / "
                         f"{r['latency_max_ms']:.1f}",
                         f"{r['cpu_per_bench_percent']:.2f}", f"{r['cpu_total_percent']:.0f}",
                         f"{r['machine_busy_percent']:.0f}", f"{r['load_average'][0]:.2f}",
                         f"{b['stall_count']} / {b['max_lateness_ms']:.1f}", rss])
    md.append(C.md_table(header, rows))
    md.append("")
    for s in results.values():
        goal = ", ".join(str(n) for n in s["goal_met_at"]) or "none"
        md.append(f"- **{s['label']}**: largest N with no missed deadline: **{_limit(s)}**; "
                  f"CPU_total ~ N^{s['growth_exponent']:.2f} over the runs below saturation; "
                  f"goal met at N = {goal}.")
    md.append(f"- Load average at the end of the runs: {la}.")
    return {"name": "scale", "machine": m, "quick": quick, "duration_s": duration,
            "results": results, "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="6 s windows, N up to 25")
    p.add_argument("--duration", type=float, default=None, help="window per N, s")
    p.add_argument("--max-n", type=int, default=None, help="largest N to try")
    p.add_argument("--only", nargs="+", choices=tuple(LAYOUTS), default=None,
                   help="run only these layouts")
    p.add_argument("--processes", type=int, default=None,
                   help="spread: worker processes (default: one per CPU)")
    p.add_argument("--ns", type=int, nargs="+", default=None,
                   help="these N instead of the sweep's (stopping at the first that "
                   "misses, no bisection)")
    args = p.parse_args(argv)
    global SPREAD_PROCESSES
    SPREAD_PROCESSES = args.processes
    run(args.quick, args.duration, args.max_n, args.only, args.ns)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
