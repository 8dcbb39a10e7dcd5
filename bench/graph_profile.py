"""Where the lock-step graph's time goes: profiles, entity counts, what-ifs (docs/performance.md).

Subcommands (each builds the graph as ``bench/graph_speed.graph_run`` does; nothing in the
project changes):

* ``cprofile`` / ``pyinstrument``: one warm-up run, then one run of the 20 s-step profile
  (1000 iterations) under cProfile (sorted by own time) or pyinstrument (0.5 ms interval;
  ``.venv/bin/pip install pyinstrument``); ``--executor events`` for the EventsExecutor;
* ``entities``: each node's subscriptions, timers (periods), services, QoS event handlers
  (waitables) and publishers: what one wait-set rebuild of the SingleThreadedExecutor walks;
* ``no-recorder``: the loop with and without the bag recorder, both executors, back to back,
  ``--repeats`` times;
* ``realtime N...``: N benches in one process in real time at 10 Hz for 15 s
  (``bench/scale.py:run_one_process``): CPU per bench, latency, missed deadlines.

    .venv/bin/python bench/graph_profile.py cprofile [--executor events]
    .venv/bin/python bench/graph_profile.py entities
    .venv/bin/python bench/graph_profile.py no-recorder [--repeats 3]
    .venv/bin/python bench/graph_profile.py realtime 1 4 10 [--executor events]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import graph_speed as G

import _common as C


def _profile():
    from pt326_control.setpoint_profile import SetpointProfile

    return SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0, 35.0), [20.0])


def profiled(tool: str, executor: str) -> None:
    prof = _profile()
    with tempfile.TemporaryDirectory() as tmp:
        G.graph_run(prof, Path(tmp) / "warm", executor=executor)
        if tool == "pyinstrument":
            from pyinstrument import Profiler

            p = Profiler(interval=0.0005)
            p.start()
            r = G.graph_run(prof, Path(tmp) / "g", executor=executor)
            p.stop()
            print(r)
            print(p.output_text(unicode=False, color=False))
        else:
            import cProfile
            import pstats

            pr = cProfile.Profile()
            pr.enable()
            r = G.graph_run(prof, Path(tmp) / "g", executor=executor)
            pr.disable()
            print(r)
            pstats.Stats(pr).sort_stats("tottime").print_stats(45)


def entities() -> None:
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bag.recorder_node import BagRecorderNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode

    kinds = ("subscriptions", "timers", "services", "clients", "guards", "waitables",
             "publishers")
    total = dict.fromkeys(kinds, 0)
    with tempfile.TemporaryDirectory() as tmp, C.make_graph() as g:
        g.add(DriverNode, use_sim_time=False, parameters={"lockstep": True, "autostart": False})
        g.add(CalibrationNode)
        g.add(ControllerNode)
        g.add(SetpointProfileNode, _profile(), parameters={"absolute_time": True})
        g.add(BagRecorderNode, Path(tmp) / "bag")
        rows = []
        for n in g.nodes:
            counts = {k: len(list(getattr(n, k))) for k in kinds}
            for k, v in counts.items():
                total[k] += v
            rows.append([n.get_name(), *counts.values(),
                         ", ".join(s.topic_name for s in n.subscriptions),
                         ", ".join(f"{t.timer_period_ns / 1e9:g} s" for t in n.timers)])
        rows.append(["total", *total.values(), "", ""])
    print(C.md_table(["node", *kinds, "subscribed", "timer periods"], rows))


def _without_recorder(profile, executor: str) -> dict:
    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import wait_for_subscribers

    with C.make_graph(executor=executor) as graph:
        driver = graph.add(DriverNode, use_sim_time=False,
                           parameters={"lockstep": True, "autostart": False})
        graph.add(CalibrationNode)
        graph.add(ControllerNode)
        graph.add(SetpointProfileNode, profile, parameters={"absolute_time": True})
        wait_for_subscribers(graph, driver, {"voltage": 1, "temperature": 1, "setpoint": 1,
                                             "actuator_command": 1})
        with C.CpuWindow() as w:
            driver.start()
            graph.spin_until(lambda: driver.sim_time >= profile.end - 1e-9, timeout=120.0)
        n = driver.samples - 1
        timeouts = driver.handshake.missed
    return {"it_per_s": n / w.wall_s, "cpu_per_it_us": 1e6 * w.cpu_s / n,
            "lockstep_timeouts": timeouts}


def no_recorder(repeats: int) -> None:
    C.print_header("the lock-step loop with and without the bag recorder", False)
    prof = _profile()
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            out = []
            for ex in ("single", "events"):
                g = G.graph_run(prof, Path(tmp) / f"g{ex}{i}", executor=ex)
                r = _without_recorder(prof, ex)
                out.append(f"{ex}: with the bag {g['it_per_s']:.0f} it/s "
                           f"{g['cpu_per_it_us']:.0f} us CPU/it; without the recorder "
                           f"{r['it_per_s']:.0f} it/s {r['cpu_per_it_us']:.0f} us CPU/it "
                           f"(timeouts {g['lockstep_timeouts']}, {r['lockstep_timeouts']})")
            print(f"run {i + 1}: " + "; ".join(out), flush=True)


def realtime(ns, executor: str) -> None:
    import scale

    C.print_header(f"N benches in one process, real time at 10 Hz, {executor} executor", False)
    keys = ("ticks", "skipped", "late", "missed", "missed_in_stall", "periods_over_1_5_Ts",
            "latency_median_ms", "latency_p99_ms", "cpu_per_bench_percent", "cpu_total_percent")
    for n in ns:
        r = scale.run_one_process(n, 15.0, executor=executor)
        print(f"{executor} N={n}: " + ", ".join(
            f"{k} {r[k]:.3g}" if isinstance(r[k], float) else f"{k} {r[k]}" for k in keys)
            + f", machine stalls {r['bare_sleep_loop']['stall_count']}", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=("cprofile", "pyinstrument", "entities", "no-recorder",
                                    "realtime"))
    p.add_argument("ns", type=int, nargs="*", default=[1, 4, 10], help="realtime: the Ns")
    p.add_argument("--executor", choices=("single", "events"), default="single")
    p.add_argument("--repeats", type=int, default=3)
    a = p.parse_args(argv)
    if a.what in ("cprofile", "pyinstrument"):
        profiled(a.what, a.executor)
    elif a.what == "entities":
        entities()
    elif a.what == "no-recorder":
        no_recorder(a.repeats)
    else:
        realtime(a.ns, a.executor)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
