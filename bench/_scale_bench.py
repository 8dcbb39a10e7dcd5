"""PT326 benches in one process, and the worker process that runs one or several of them.

A bench = ``driver`` (simulated backend, real time: its timer at 0.1 s on wall time; the
instrumented subclass of bench/_timed_driver.py) + ``calibration`` + ``switching_pi`` +
``setpoint_profile`` (35 -> 45 -> 55 -> 45 -> 35 degC, 20 s steps, repeating), all with
``use_sim_time: false``, under the namespace ``/benchK``. Benches sharing a process share one
:class:`InProcessGraph`: one rclpy context (one DDS participant) and one executor spinning
every node (``SingleThreadedExecutor`` or ``EventsExecutor``: bench/_common.py
``make_graph(executor=...)``); the graph's ``namespace`` is set before each bench's nodes are
added (``InProcessGraph.add`` puts every node in ``graph.namespace``).

As a script (the worker of bench/scale.py's multi-process layouts)::

    python bench/_scale_bench.py NAMESPACES DURATION_S [single|events]

``NAMESPACES``: one namespace (``/bench3``) or several separated by commas
(``/bench1,/bench3,/bench5``); the executor defaults to ``single``. Builds the benches, waits
until every loop is connected and answering, prints ``ready {json}`` (pid, RSS, executor),
waits for a line ``go`` on stdin while the loops run, then measures DURATION_S seconds and
prints ``result {json}``: ``benches`` (one figures dict per namespace, see
:func:`bench_figures`), the process's CPU and wall seconds over the window, RSS, executor.
"""

from __future__ import annotations

import json
import os
import select
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C
from _sleep_baseline import overlaps

TS = 0.1
WARMUP_ANSWERS = 5


def quiet(namespaces) -> None:
    """Keep the nodes' INFO lines out of the output (warnings and errors still show)."""
    import rclpy.logging
    for ns in namespaces:
        for node in ("driver", "calibration", "switching_pi", "setpoint_profile"):
            name = f"{ns.strip('/').replace('/', '.')}.{node}" if ns.strip("/") else node
            rclpy.logging.set_logger_level(name, rclpy.logging.LoggingSeverity.WARN)


def build_bench(graph, namespace: str):
    """Add one bench's four nodes to ``graph`` under ``namespace``; return its driver."""
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile import SetpointProfile
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode

    from _timed_driver import TimedDriverNode

    graph.namespace = namespace
    driver = graph.add(TimedDriverNode, use_sim_time=False, parameters={"lockstep": False})
    graph.add(CalibrationNode, use_sim_time=False)
    graph.add(ControllerNode, use_sim_time=False)
    graph.add(SetpointProfileNode,
              SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0, 35.0), [20.0]),
              use_sim_time=False, parameters={"repeat": True})
    return driver


def wait_answering(graph, drivers, timeout: float) -> None:
    """Spin until every driver's loop is connected and has had a few answers."""
    ok = graph.spin_until(lambda: all(d.commands_received >= WARMUP_ANSWERS for d in drivers),
                          timeout)
    if not ok:
        slow = sum(d.commands_received < WARMUP_ANSWERS for d in drivers)
        raise TimeoutError(f"{slow} of {len(drivers)} benches not answering after {timeout} s")


def measure(graph, drivers, duration: float) -> tuple[list[dict], float, float]:
    """Record ``duration`` seconds of every bench: per-bench figures, CPU s, wall s."""
    for d in drivers:
        d.arm()
    with C.CpuWindow() as w:
        graph.spin_for(duration)
    for d in drivers:
        d.stop_recording()
    graph.spin_for(0.3)  # answers in flight
    return [bench_figures(d) for d in drivers], w.cpu_s, w.wall_s


def bench_figures(d) -> dict:
    """One bench's window: counts, periods, latencies with their intervals ([sample out,
    answer in], perf_counter s) and the interval of every missed deadline (late: [sample out,
    next sample out]; skipped: [tick, next tick])."""
    skips = d.skip_intervals()
    misses = [[a, b, "late"] for a, b in d.late_intervals]
    misses += [[a, b, "skipped"] for a, b, k in skips for _ in range(k)]
    return {"ticks": len(d.timer_stamps), "skipped": sum(k for _, _, k in skips),
            "late": d.late, "unanswered": d.unanswered(), "unmatched": d.unmatched,
            "periods_ms": [1e3 * p for p in d.periods()],
            "latencies_ms": [1e3 * v for v in d.latencies],
            "answered": [[a, b] for a, b in d.answered], "misses": misses}


def pool(figures: list[dict], stalls: list) -> dict:
    """Pool per-bench figures (from one process or many); ``stalls``: the bare sleep loops'
    stall intervals over the same window. Misses and latencies whose interval overlaps a
    stall are counted apart: ``latency_*_outside_stall_ms`` leave out the samples whose
    [sample out, answer in] overlaps a stall, ``latency_*_ms`` take every sample."""
    periods = [p for f in figures for p in f["periods_ms"]]
    lat = [v for f in figures for v in f["latencies_ms"]]
    lat_out = [v for f in figures for v, iv in zip(f["latencies_ms"], f["answered"])
               if not overlaps(iv, stalls)]
    dev = [abs(p - 1e3 * TS) for p in periods]
    misses = [m for f in figures for m in f["misses"]]
    in_stall = sum(1 for m in misses if overlaps(m[:2], stalls))
    return {"benches": len(figures), "ticks": sum(f["ticks"] for f in figures),
            "skipped": sum(f["skipped"] for f in figures),
            "late": sum(f["late"] for f in figures),
            "missed": len(misses), "missed_in_stall": in_stall,
            "missed_outside_stall": len(misses) - in_stall,
            "unanswered": sum(f["unanswered"] for f in figures),
            "unmatched": sum(f["unmatched"] for f in figures),
            "benches_missing": sum(1 for f in figures if f["late"] or f["skipped"]),
            "missed_per_1000": 1000.0 * sum(f["late"] + f["skipped"] for f in figures)
            / max(1, sum(f["ticks"] + f["skipped"] for f in figures)),
            "period_std_ms": statistics.pstdev(periods) if len(periods) > 1 else float("nan"),
            "period_max_dev_ms": max(dev) if dev else float("nan"),
            "periods_over_1_5_Ts": sum(p > 1.5e3 * TS for p in periods),
            "latency_samples": len(lat), "latency_samples_in_stall": len(lat) - len(lat_out),
            "latency_median_ms": C.median(lat), "latency_p99_ms": C.percentile(lat, 99),
            "latency_max_ms": max(lat) if lat else float("nan"),
            "latency_median_outside_stall_ms": C.median(lat_out),
            "latency_p99_outside_stall_ms": C.percentile(lat_out, 99),
            "latency_max_outside_stall_ms": max(lat_out) if lat_out else float("nan")}


def worker(namespaces: list[str], duration: float, executor: str = "single") -> int:
    with C.make_graph(namespace=namespaces[0], executor=executor) as graph:
        quiet(namespaces)
        drivers = [build_bench(graph, ns) for ns in namespaces]
        wait_answering(graph, drivers, 120.0 + 2.0 * len(namespaces))
        print("ready " + json.dumps({"pid": os.getpid(), "rss_mb": C.proc_rss_mb(os.getpid()),
                                     "executor": C.executor_name(graph),
                                     "benches": len(drivers)}), flush=True)
        graph.spin_until(lambda: bool(select.select([sys.stdin], [], [], 0)[0]), timeout=3600)
        sys.stdin.readline()
        figures, cpu_s, wall_s = measure(graph, drivers, duration)
        print("result " + json.dumps({"benches": figures, "cpu_s": cpu_s, "wall_s": wall_s,
                                      "rss_mb": C.proc_rss_mb(os.getpid()),
                                      "executor": C.executor_name(graph)}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(worker(sys.argv[1].split(","), float(sys.argv[2]),
                            sys.argv[3] if len(sys.argv) > 3 else "single"))
