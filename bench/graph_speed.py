"""Lock-step simulation speed through the real DDS graph, against the pure cores in one loop.

What it measures
----------------
* **Graph**: the closed loop exactly as ``pt326_control.experiment.run_closed_loop`` builds it
  — one :class:`InProcessGraph` (one rclpy context, one ``SingleThreadedExecutor``), the
  ``driver`` (simulated backend, ``lockstep: true``, publishing /clock), ``calibration``,
  ``switching_pi`` (defaults: the paper's eq. 3 gains, anti-windup form), ``setpoint_profile``
  (the main job's 35 -> 45 -> 55 -> 45 -> 35 degC profile, ``absolute_time``) and the bag
  recorder (MCAP, every graph topic) — and times only the loop: from ``driver.start()`` until
  the driver's sim time reaches the profile's end (graph construction, discovery, the drain
  and the bag's read-back are outside the window). One loop iteration = one sample: /clock and
  ``voltage`` published, ``temperature`` converted, ``actuator_command`` answered, the plant
  advanced by Ts. Reported as iterations per second and as a multiple of real time at
  Ts = 0.1 s (iterations/s x Ts), with the process CPU time over the window (all threads, the
  DDS ones too) and the number of lock-step timeouts (samples the driver moved on without an
  answer; must be 0 for the figure to mean anything).
* **Pure cores**: the same loop with no middleware, in one Python loop —
  ``PT326Plant.measure`` -> ``Calibration.temperature`` -> ``SetpointProfile.value_at`` ->
  ``SwitchingPI.update`` -> ``PT326Plant.set_input`` -> ``PT326Plant.step(Ts)``, the same plant
  parameters and noise seed as the driver's defaults. A second pass times each call on its
  own (``time.perf_counter`` around each), to show where the pure loop's time goes.
* **Ratio**: median pure iterations/s over median graph iterations/s, both from this run.
* **What-if**: the same graph with the InProcessGraph's ``SingleThreadedExecutor`` replaced by
  ``rclpy.experimental.EventsExecutor`` (swapped in by this script before any node is added;
  no project code changes), to show what the executor costs. Labelled as such everywhere.
* For reference, one call of ``run_closed_loop`` itself (full mode only): the wall time it
  reports (graph build, discovery, loop, drain, shutdown), and the whole call timed here
  (also the bag read-back, the figure and the metrics).

Each figure is the median of repeated runs (the min..max of the runs is printed next to it).
``--quick``: a 100 s simulated profile (1000 iterations), 3 repetitions, no run_closed_loop.

    .venv/bin/python bench/graph_speed.py [--quick] [--repeats N]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C  # noqa: E402

TS = 0.1


def _profile(quick: bool):
    from pt326_control.setpoint_profile import SetpointProfile, paper_experiment

    if quick:  # the same three regions, shorter steps
        return SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0, 35.0), [20.0])
    return paper_experiment()


def graph_run(profile, workdir: Path, executor: str = "single") -> dict:
    """One lock-step run through the graph, built as run_closed_loop builds it
    (``executor="events"``: the what-if with rclpy's EventsExecutor)."""
    from pt326_driver.in_process_graph import wait_for_subscribers
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_control.controller_node import ControllerNode
    from pt326_driver.calibration_node import CalibrationNode
    from pt326_driver.driver_node import DriverNode
    from pt326_driver.recorder_node import BagRecorderNode

    bag = workdir / "bag"
    with C.make_graph(executor=executor) as graph:
        driver = graph.add(DriverNode, use_sim_time=False,
                           parameters={"lockstep": True, "autostart": False})
        graph.add(CalibrationNode)
        graph.add(ControllerNode)
        graph.add(SetpointProfileNode, profile, parameters={"absolute_time": True})
        recorder = graph.add(BagRecorderNode, bag)
        wait_for_subscribers(graph, driver, {"voltage": 2, "temperature": 2, "setpoint": 2,
                                             "actuator_command": 2, "applied_command": 1,
                                             "active_region": 1})
        with C.CpuWindow() as w:
            driver.start()
            ok = graph.spin_until(lambda: driver.sim_time >= profile.end - 1e-9,
                                  timeout=max(120.0, profile.end))
            samples = driver.samples
        if not ok:
            raise TimeoutError(f"the loop stalled at sim time {driver.sim_time:.1f} s")
        driver.pause()
        graph.spin_until(lambda: recorder.count("actuator_command") >= samples, timeout=10.0)
        missed = driver.handshake.missed  # lock-step timeouts
        final_t = driver.backend.plant.temperature
        recorded = recorder.count("actuator_command")
    iterations = samples - 1  # the first sample is published by start(), not by a step
    return {"iterations": iterations, "wall_s": w.wall_s, "cpu_s": w.cpu_s,
            "it_per_s": iterations / w.wall_s, "cpu_per_it_us": 1e6 * w.cpu_s / iterations,
            "lockstep_timeouts": missed, "recorded_commands": recorded,
            "final_temperature": final_t}


def _cores():
    from pt326_control.switching_pi import SwitchingPI, SwitchingPIConfig
    from pt326_driver.calibration import Calibration
    from pt326_sim.plant import PlantParams, PT326Plant

    return PT326Plant(PlantParams(), seed=0), Calibration(), SwitchingPI(SwitchingPIConfig())


def pure_run(profile) -> dict:
    """The same loop, the pure cores called directly."""
    plant, cal, pi = _cores()
    n = round(profile.end / TS)
    with C.CpuWindow() as w:
        t = 0.0
        for _ in range(n):
            v = plant.measure()
            temp = cal.temperature(v)
            u = pi.update(profile.value_at(t), temp).output
            plant.set_input(u)
            plant.step(TS)
            t += TS
    return {"iterations": n, "wall_s": w.wall_s, "cpu_s": w.cpu_s, "it_per_s": n / w.wall_s,
            "final_temperature": plant.temperature}


def pure_breakdown(profile) -> dict:
    """Time of each core call on its own (median over the loop, microseconds)."""
    plant, cal, pi = _cores()
    pc = time.perf_counter
    n = round(profile.end / TS)
    cost = {"measure": [], "temperature": [], "update": [], "set_input+step": []}
    t = 0.0
    for _ in range(n):
        a = pc(); v = plant.measure()  # noqa: E702
        b = pc(); temp = cal.temperature(v)  # noqa: E702
        c = pc(); u = pi.update(profile.value_at(t), temp).output  # noqa: E702
        d = pc(); plant.set_input(u); plant.step(TS)  # noqa: E702
        e = pc()
        cost["measure"].append(b - a)
        cost["temperature"].append(c - b)
        cost["update"].append(d - c)
        cost["set_input+step"].append(e - d)
        t += TS
    return {k: 1e6 * C.median(v) for k, v in cost.items()}


def reference_run_closed_loop(profile, workdir: Path) -> dict:
    from pt326_control.experiment import run_closed_loop

    t0 = time.perf_counter()
    r = run_closed_loop(workdir / "rcl", profile)
    call_s = time.perf_counter() - t0
    return {"wall_s": r.wall_s, "call_s": call_s, "sim_s": r.sim_s, "samples": r.samples,
            "x_real_time": r.sim_s / r.wall_s, "x_real_time_call": r.sim_s / call_s}


def run(quick: bool = False, repeats: int | None = None) -> dict:
    m = C.print_header("graph speed: lock-step loop through DDS vs. the pure cores", quick)
    repeats = repeats or (3 if quick else 5)
    profile = _profile(quick)
    print(f"profile {list(profile.values)} degC, {profile.end:.0f} s simulated = "
          f"{round(profile.end / TS)} iterations at Ts {TS} s; {repeats} repetitions each")
    graph, pure, events = [], [], []
    with tempfile.TemporaryDirectory(prefix="bench_graph_speed_") as tmp:
        pure_run(_profile(True))  # warm-up (imports, scipy's first calls)
        for i in range(repeats):
            g = graph_run(profile, Path(tmp) / f"g{i}")
            p = pure_run(profile)
            e = graph_run(profile, Path(tmp) / f"e{i}", executor="events")
            graph.append(g)
            pure.append(p)
            events.append(e)
            print(f"  run {i + 1}: graph {g['it_per_s']:8.1f} it/s ({g['it_per_s'] * TS:6.1f}x "
                  f"real time, {g['cpu_per_it_us']:.0f} us CPU/it, lock-step timeouts "
                  f"{g['lockstep_timeouts']}), pure cores {p['it_per_s']:9.1f} it/s; what-if "
                  f"EventsExecutor {e['it_per_s']:8.1f} it/s (timeouts {e['lockstep_timeouts']})",
                  flush=True)
        breakdown = pure_breakdown(profile)
        rcl = None if quick else reference_run_closed_loop(profile, Path(tmp))

    g_med = C.median(r["it_per_s"] for r in graph)
    p_med = C.median(r["it_per_s"] for r in pure)
    cpu_med = C.median(r["cpu_per_it_us"] for r in graph)
    ratio = p_med / g_med
    # the same ratio per repetition (graph and pure measured back to back)
    ratios = [p["it_per_s"] / g["it_per_s"] for g, p in zip(graph, pure)]
    timeouts = sum(r["lockstep_timeouts"] for r in graph)
    e_med = C.median(r["it_per_s"] for r in events)
    e_cpu = C.median(r["cpu_per_it_us"] for r in events)
    e_timeouts = sum(r["lockstep_timeouts"] for r in events)
    e_speedup = [e["it_per_s"] / g["it_per_s"] for g, e in zip(graph, events)]
    print(f"graph (DDS, 5 nodes + bag): median {g_med:.1f} it/s = {g_med * TS:.1f}x real time "
          f"at Ts {TS} s (runs {C.spread(r['it_per_s'] for r in graph)} it/s); "
          f"{cpu_med:.0f} us process CPU per iteration; lock-step timeouts {timeouts}")
    print(f"pure cores, one loop: median {p_med:.1f} it/s = {p_med * TS:.0f}x real time "
          f"(runs {C.spread(r['it_per_s'] for r in pure)} it/s)")
    print(f"ratio pure/graph: {ratio:.1f} (per repetition {C.spread(ratios)})")
    print(f"what-if, the same graph on rclpy.experimental.EventsExecutor: median {e_med:.1f} it/s "
          f"= {e_med * TS:.1f}x real time, {e_cpu:.0f} us CPU/it, {e_med / g_med:.2f}x the "
          f"SingleThreadedExecutor (per repetition {C.spread(e_speedup)}); lock-step timeouts "
          f"{e_timeouts}")
    print("pure loop, median cost per call (us): "
          + ", ".join(f"{k} {v:.1f}" for k, v in breakdown.items()))
    print(f"sanity: final plant temperature graph {graph[0]['final_temperature']:.2f} degC, "
          f"pure {pure[0]['final_temperature']:.2f} degC")
    if rcl:
        print(f"run_closed_loop itself: {rcl['samples']} samples, {rcl['sim_s']:.0f} s simulated; "
              f"its own wall_time_s (graph build, discovery, loop, drain, shutdown) "
              f"{rcl['wall_s']:.1f} s = {rcl['x_real_time']:.1f}x real time; the whole call "
              f"(also the bag read-back, figure and metrics) {rcl['call_s']:.1f} s = "
              f"{rcl['x_real_time_call']:.1f}x real time")

    rows = [["graph: lock-step through DDS (driver, calibration, switching_pi, setpoint, bag)",
             f"{g_med:.1f}", C.spread(r["it_per_s"] for r in graph), f"{g_med * TS:.1f}x",
             f"{cpu_med:.0f}"],
            ["what-if: the same graph, rclpy `EventsExecutor` swapped in (no code changed)",
             f"{e_med:.1f}", C.spread(r["it_per_s"] for r in events), f"{e_med * TS:.1f}x",
             f"{e_cpu:.0f}"],
            ["pure cores in one Python loop (no middleware)", f"{p_med:.1f}",
             C.spread(r["it_per_s"] for r in pure), f"{p_med * TS:.0f}x",
             f"{1e6 * C.median(r['cpu_s'] / r['iterations'] for r in pure):.0f}"]]
    md = [f"Profile {list(profile.values)} degC, {profile.end:.0f} s simulated "
          f"({round(profile.end / TS)} iterations at Ts = {TS} s); median of {repeats} "
          "repetitions (graph and pure loop alternated); window = from `driver.start()` to the "
          "last sample (graph build, discovery and bag read-back excluded).", "",
          C.md_table(["loop", "iterations/s (median)", "runs min..max", "x real time",
                      "CPU us/iteration"], rows), "",
          f"- Ratio pure/graph: **{ratio:.1f}** (per repetition {C.spread(ratios)}); "
          f"lock-step timeouts in the graph runs: {timeouts}.",
          f"- What-if EventsExecutor / SingleThreadedExecutor: **{e_med / g_med:.2f}x** (per "
          f"repetition {C.spread(e_speedup)}; lock-step timeouts {e_timeouts}); experimental "
          "in rclpy, measured here only to show what the executor costs.",
          "- Pure loop, median cost per call: "
          + ", ".join(f"`{k}` {v:.1f} us" for k, v in breakdown.items()) + "."]
    if rcl:
        md.append(f"- `run_closed_loop` itself (one run, {rcl['sim_s']:.0f} s simulated): its "
                  f"reported wall time (graph build, discovery, loop, drain, shutdown) "
                  f"{rcl['wall_s']:.1f} s = {rcl['x_real_time']:.1f}x real time; the whole call, "
                  f"with the bag read-back, figure and metrics, {rcl['call_s']:.1f} s = "
                  f"{rcl['x_real_time_call']:.1f}x real time.")
    return {"name": "graph_speed", "machine": m, "quick": quick, "repeats": repeats,
            "graph_it_per_s": g_med, "graph_x_real_time": g_med * TS,
            "graph_cpu_us_per_it": cpu_med, "pure_it_per_s": p_med,
            "pure_x_real_time": p_med * TS, "ratio": ratio, "ratios": ratios,
            "lockstep_timeouts": timeouts, "breakdown_us": breakdown,
            "events_executor_it_per_s": e_med, "events_executor_speedup": e_med / g_med,
            "events_runs": events,
            "run_closed_loop": rcl, "graph_runs": graph, "pure_runs": pure,
            "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="short profile, 3 repetitions")
    p.add_argument("--repeats", type=int, default=None, help="repetitions (default 5; quick 3)")
    args = p.parse_args(argv)
    run(args.quick, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
