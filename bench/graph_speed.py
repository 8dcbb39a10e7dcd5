"""Lock-step simulation speed through the real DDS graph, against the pure cores in one loop.

What it measures
----------------
* **Graph**: the closed loop exactly as ``pt326_control.experiment.run_closed_loop`` builds it
  — one :class:`InProcessGraph` (one rclpy context, the project's executor: rclpy's
  ``EventsExecutor``, ``pt326_driver/ros/executors.py``), the ``driver`` (simulated backend,
  ``lockstep: true``, publishing /clock), ``calibration``, ``switching_pi`` (its defaults: the
  paper's eq. 3 gains, positional form), ``setpoint_profile`` (the main job's 35 -> 45 -> 55 ->
  45 -> 35 degC profile, ``absolute_time``) and the bag recorder (MCAP, every graph topic) —
  and times only the loop: from ``driver.start()`` until the driver's sim time reaches the
  profile's end (graph construction, discovery, the drain and the bag's read-back are outside
  the window). One loop iteration = one sample: /clock and ``voltage`` published,
  ``temperature`` converted, ``actuator_command`` answered, the plant advanced by Ts. Reported
  as iterations per second and as a multiple of real time at Ts = 0.1 s (iterations/s x Ts),
  with the process CPU time over the window (all threads, the DDS ones too) and the number of
  lock-step timeouts (samples the driver moved on without an answer; must be 0 for the figure
  to mean anything). The same graph is also run on the ``SingleThreadedExecutor``
  (``executor="single"``, what ``PT326_EXECUTOR=single`` or an rclpy without the
  EventsExecutor gives).
* **Pure cores**: the same loop with no middleware, in one Python loop —
  ``PT326Plant.measure`` -> ``Calibration.temperature`` -> ``SetpointProfile.value_at`` ->
  the controller's ``update`` -> ``PT326Plant.set_input`` -> ``PT326Plant.step(Ts)``, the same plant
  parameters and noise seed as the driver's defaults. A second pass times each call on its
  own (``time.perf_counter`` around each), to show where the pure loop's time goes.
* **Ratio**: median pure iterations/s over median graph iterations/s, both from this run.
* **Bare graph**: three nodes and nothing else — ``source`` publishes sample k on ``a``,
  ``relay`` answers on ``b``, ``sink`` answers on ``c``, and ``source`` publishes sample k + 1
  when that answer arrives: the same three hops per iteration as driver -> calibration ->
  switching_pi -> driver, std_msgs/Float64, the same QoS (``SAMPLE_QOS``), the same
  :class:`InProcessGraph` (one context, its executor) spun by the same ``spin_until`` loop,
  ``use_sim_time`` false. Default rclpy ``Node`` options (parameter services, /rosout, QoS event
  handlers: what every rclpy node carries) and, as a second reference, ``minimal`` nodes
  (``start_parameter_services=False``, ``enable_rosout=False``, no default QoS event handlers).
  The graph's rate is given as a fraction of the bare graph's, measured in the same run.
* **Message pattern**: the graph's own message pattern with none of its work — nodes named
  as the graph's, the same topics, types, QoS, publishers and subscribers (the recorder's
  five per-sample subscriptions, raw, writing nothing; one /clock subscription), each callback
  only passing a message on — so that graph / pattern says what the nodes' work costs beyond
  the deliveries the interface needs per sample (10, against the bare ring's 3).
* **What-if** (``--what-if``): the same graph with *lean nodes* (rclpy's ``Node`` patched for
  the run only: no parameter services, no /rosout, no default QoS event handlers; the wait set
  shrinks from about 120 entities to about 24), on both executors.
* For reference, one call of ``run_closed_loop`` itself (full mode only): the wall time it
  reports (graph build, discovery, loop, drain, shutdown), and the whole call timed here
  (also the bag read-back, the figure and the metrics).

Each figure is the median of repeated runs (the min..max of the runs is printed next to it).
``--quick``: a 100 s simulated profile (1000 iterations), 3 repetitions, no run_closed_loop.

    .venv/bin/python bench/graph_speed.py [--quick] [--repeats N] [--what-if]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C

TS = 0.1


def _profile(quick: bool):
    from pt326_control.setpoint_profile import SetpointProfile, paper_experiment

    if quick:  # the same three regions, shorter steps
        return SetpointProfile.from_steps((35.0, 45.0, 55.0, 45.0, 35.0), [20.0])
    return paper_experiment()


def graph_run(profile, workdir: Path, executor: str | None = None,
              lean: bool = False) -> dict:
    """One lock-step run through the graph, built as run_closed_loop builds it (``executor``:
    None = the project's, "events" or "single"; ``lean``: the what-if with every node built
    without parameter services, /rosout and QoS event handlers)."""
    import contextlib

    from pt326_control.controller_node import ControllerNode
    from pt326_control.setpoint_profile_node import SetpointProfileNode
    from pt326_driver.bag.recorder_node import BagRecorderNode
    from pt326_driver.bench.calibration_node import CalibrationNode
    from pt326_driver.bench.driver_node import DriverNode
    from pt326_driver.ros.in_process_graph import wait_for_subscribers

    bag = workdir / "bag"
    with C.make_graph(executor=executor) as graph:
        with (_LeanNodes() if lean else contextlib.nullcontext()):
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


# ---- the bare graph: three nodes in a ring, nothing else ---------------------------------
def _bare_node_classes():
    from rclpy.node import Node
    from std_msgs.msg import Float64

    from pt326_driver.ros.node_tools import SAMPLE_QOS

    class Source(Node):
        def __init__(self, iterations: int, **kw) -> None:
            super().__init__("source", **kw)
            self.iterations, self.answers = iterations, 0
            self._pub = self.create_publisher(Float64, "a", SAMPLE_QOS)
            self.create_subscription(Float64, "c", self._on_answer, SAMPLE_QOS)

        def start(self) -> None:
            self._pub.publish(Float64(data=0.0))

        def _on_answer(self, msg) -> None:
            self.answers += 1
            if self.answers < self.iterations:
                self._pub.publish(Float64(data=msg.data + 1.0))

    class Relay(Node):
        def __init__(self, name: str, sub: str, pub: str, **kw) -> None:
            super().__init__(name, **kw)
            self._pub = self.create_publisher(Float64, pub, SAMPLE_QOS)
            self.create_subscription(Float64, sub, lambda m: self._pub.publish(m), SAMPLE_QOS)

    return Source, Relay


def _pattern_node_classes():
    """The graph's message pattern with none of its work: the same topics, types, QoS,
    publishers and subscribers per sample, every callback doing nothing but pass it on."""
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock as ClockMsg
    from sensor_msgs.msg import Temperature
    from std_msgs.msg import Float64, UInt8

    from pt326_driver.ros.node_tools import CLOCK_QOS, SAMPLE_QOS

    class Driver(Node):  # /clock + voltage per sample, applied_command per answer
        def __init__(self, iterations: int, **kw) -> None:
            super().__init__("driver", **kw)
            self.iterations, self.answers = iterations, 0
            self._clock = self.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
            self._voltage = self.create_publisher(Float64, "voltage", SAMPLE_QOS)
            self._applied = self.create_publisher(Float64, "applied_command", SAMPLE_QOS)
            self.create_subscription(Float64, "actuator_command", self._on_command, SAMPLE_QOS)

        def start(self) -> None:
            self._sample()

        def _sample(self) -> None:
            clock = ClockMsg()
            clock.clock.sec, clock.clock.nanosec = divmod(self.answers * 100_000_000,
                                                          1_000_000_000)
            self._clock.publish(clock)
            self._voltage.publish(Float64(data=1.0))

        def _on_command(self, msg) -> None:
            self.answers += 1
            if self.answers < self.iterations:
                self._applied.publish(Float64(data=msg.data))
                self._sample()

    class Calibration(Node):
        def __init__(self, **kw) -> None:
            super().__init__("calibration", **kw)
            self._pub = self.create_publisher(Temperature, "temperature", SAMPLE_QOS)
            self.create_subscription(Float64, "voltage", self._on_voltage, SAMPLE_QOS)

        def _on_voltage(self, msg) -> None:
            out = Temperature(temperature=msg.data)
            out.header.stamp = self.get_clock().now().to_msg()
            self._pub.publish(out)

    class Controller(Node):
        def __init__(self, **kw) -> None:
            super().__init__("switching_pi", **kw)
            self._cmd = self.create_publisher(Float64, "actuator_command", SAMPLE_QOS)
            self._region = self.create_publisher(UInt8, "active_region", SAMPLE_QOS)
            self.create_subscription(Float64, "applied_command", lambda m: None, SAMPLE_QOS)
            self.create_subscription(Temperature, "temperature", self._on_temperature,
                                     SAMPLE_QOS)

        def _on_temperature(self, msg) -> None:
            self._cmd.publish(Float64(data=1.0))
            self._region.publish(UInt8(data=1))

    class Recorder(Node):  # the bag recorder's subscriptions, raw, writing nothing
        def __init__(self, **kw) -> None:
            super().__init__("bag_recorder", **kw)
            for topic, kind in (("voltage", Float64), ("temperature", Temperature),
                                ("actuator_command", Float64), ("applied_command", Float64),
                                ("active_region", UInt8)):
                self.create_subscription(kind, topic, lambda data: None, SAMPLE_QOS, raw=True)

    return Driver, Calibration, Controller, Recorder


def pattern_run(iterations: int, executor: str | None = None) -> dict:
    """The graph's message pattern (``_pattern_node_classes``), ``iterations`` samples."""
    from pt326_driver.ros.in_process_graph import wait_for_subscribers

    Driver, Calibration, Controller, Recorder = _pattern_node_classes()
    with C.make_graph(executor=executor) as graph:
        driver = graph.add(Driver, iterations, use_sim_time=False)
        graph.add(Calibration)
        graph.add(Controller)
        graph.add(Recorder)
        wait_for_subscribers(graph, driver, {"voltage": 2, "temperature": 2,
                                             "actuator_command": 2, "applied_command": 2,
                                             "active_region": 1, "/clock": 1})
        return _timed_ring(graph, driver, iterations, "the pattern graph")


class _LeanNodes:
    """Context manager: every rclpy Node built inside has no parameter services, no /rosout
    publisher and no default QoS event handlers (a what-if: nothing in the project changes)."""

    def __enter__(self):
        import rclpy.node as rn
        from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks

        self._rn, self._saved = rn, (rn.Node.__init__, rn.PublisherEventCallbacks,
                                     rn.SubscriptionEventCallbacks)
        init = rn.Node.__init__

        def lean_init(node, *args, **kwargs):
            kwargs.setdefault("start_parameter_services", False)
            kwargs.setdefault("enable_rosout", False)
            init(node, *args, **kwargs)

        rn.Node.__init__ = lean_init
        rn.PublisherEventCallbacks = lambda: PublisherEventCallbacks(use_default_callbacks=False)
        rn.SubscriptionEventCallbacks = lambda: SubscriptionEventCallbacks(
            use_default_callbacks=False)
        return self

    def __exit__(self, *exc):
        rn = self._rn
        rn.Node.__init__, rn.PublisherEventCallbacks, rn.SubscriptionEventCallbacks = self._saved


def bare_run(iterations: int, executor: str | None = None, minimal: bool = False) -> dict:
    """The bare ring source -> relay -> sink -> source, ``iterations`` round trips."""
    import contextlib

    from pt326_driver.ros.in_process_graph import wait_for_subscribers

    Source, Relay = _bare_node_classes()
    with (_LeanNodes() if minimal else contextlib.nullcontext()):
        graph = C.make_graph(executor=executor)
        source = graph.add(Source, iterations, use_sim_time=False)
        graph.add(Relay, "relay", "a", "b", use_sim_time=False)
        graph.add(Relay, "sink", "b", "c", use_sim_time=False)
    with graph:
        wait_for_subscribers(graph, source, {"a": 1})
        sink = graph.nodes[-1]
        wait_for_subscribers(graph, sink, {"c": 1})
        return _timed_ring(graph, source, iterations, "the bare graph")


def _timed_ring(graph, head, iterations: int, what: str) -> dict:
    """Time a reference graph from ``head.start()`` until it has ``iterations`` answers."""
    with C.CpuWindow() as w:
        head.start()
        ok = graph.spin_until(lambda: head.answers >= iterations, timeout=120.0)
    if not ok:
        raise TimeoutError(f"{what} stalled after {head.answers} iterations")
    return {"iterations": iterations, "wall_s": w.wall_s, "cpu_s": w.cpu_s,
            "it_per_s": iterations / w.wall_s, "cpu_per_it_us": 1e6 * w.cpu_s / iterations}


def _cores():
    """The graph's nodes' defaults as pure cores: the plant, eq. (1), the controller."""
    from pt326_control.control_loop import loop_parameters
    from pt326_control.controllers import DEFAULT_FORM, all_parameters, make_controller
    from pt326_driver.bench.calibration import Calibration
    from pt326_sim.plant import PlantParams, PT326Plant

    values = (loop_parameters() + all_parameters()).defaults()
    return PT326Plant(PlantParams(), seed=0), Calibration(), make_controller(DEFAULT_FORM, values)


def pure_run(profile) -> dict:
    """The same loop without the middleware: the one closed-loop simulation of the cores
    (``pt326_control.closed_loop.simulate``: bench loop with its interlock, eq. 1, the control
    loop, the controller)."""
    from pt326_control.closed_loop import simulate
    from pt326_driver.bench.backends.simulated import SimulatedBackend

    plant, _, controller = _cores()
    with C.CpuWindow() as w:
        run = simulate(SimulatedBackend(plant), controller, profile)
    n = len(run.t)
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


#: The loops each repetition runs, in this order (graph and references back to back).
#: (key, label, executor, what)
LOOPS = [
    ("graph", "graph: lock-step through DDS (driver, calibration, switching_pi, setpoint, bag), "
     "EventsExecutor (the project's)", "events", "graph"),
    ("bare", "bare graph: source -> relay -> sink -> source, default rclpy nodes, "
     "EventsExecutor", "events", "bare"),
    ("pattern", "the graph's message pattern with none of its work (same topics, types, "
     "QoS, subscribers; callbacks only pass it on), EventsExecutor", "events", "pattern"),
    ("graph_single", "the same graph on the SingleThreadedExecutor", "single", "graph"),
    ("bare_single", "bare graph on the SingleThreadedExecutor", "single", "bare"),
    ("bare_minimal", "bare graph, minimal nodes (no parameter services, /rosout, QoS event "
     "handlers), SingleThreadedExecutor", "single", "bare_minimal"),
]
WHAT_IF_LOOPS = [
    ("events_lean", "what-if: the graph with lean nodes (no parameter services, /rosout, QoS "
     "event handlers; rclpy patched for the run), EventsExecutor", "events", "graph_lean"),
    ("single_lean", "what-if: lean nodes on the SingleThreadedExecutor", "single",
     "graph_lean"),
]


def _one(what: str, executor: str, profile, workdir: Path) -> dict:
    iterations = round(profile.end / TS)
    if what == "graph":
        return graph_run(profile, workdir, executor=executor)
    if what == "graph_lean":
        return graph_run(profile, workdir, executor=executor, lean=True)
    if what == "pattern":
        return pattern_run(iterations, executor=executor)
    return bare_run(iterations, executor=executor, minimal=what == "bare_minimal")


def run(quick: bool = False, repeats: int | None = None, what_if: bool = False) -> dict:
    m = C.print_header("graph speed: lock-step loop through DDS vs. a bare graph and the pure "
                       "cores", quick)
    repeats = repeats or (3 if quick else 5)
    profile = _profile(quick)
    loops = LOOPS + (WHAT_IF_LOOPS if what_if else [])
    print(f"profile {list(profile.values)} degC, {profile.end:.0f} s simulated = "
          f"{round(profile.end / TS)} iterations at Ts {TS} s; {repeats} repetitions each")
    runs: dict[str, list[dict]] = {key: [] for key, *_ in loops}
    pure = []
    with tempfile.TemporaryDirectory(prefix="bench_graph_speed_") as tmp:
        pure_run(_profile(True))  # warm-up (imports, scipy's first calls)
        bare_run(200)
        for i in range(repeats):
            line = []
            for key, _, executor, what in loops:
                r = _one(what, executor, profile, Path(tmp) / f"{key}{i}")
                runs[key].append(r)
                t = r.get("lockstep_timeouts")
                line.append(f"{key} {r['it_per_s']:.0f} it/s ({r['cpu_per_it_us']:.0f} us CPU)"
                            + (f" timeouts {t}" if t else ""))
            p = pure_run(profile)
            pure.append(p)
            print(f"  run {i + 1}: " + "; ".join(line) + f"; pure {p['it_per_s']:.0f} it/s",
                  flush=True)
        breakdown = pure_breakdown(profile)
        rcl = None if quick else reference_run_closed_loop(profile, Path(tmp))

    med = {k: C.median(r["it_per_s"] for r in v) for k, v in runs.items()}
    cpu = {k: C.median(r["cpu_per_it_us"] for r in v) for k, v in runs.items()}
    p_med = C.median(r["it_per_s"] for r in pure)
    g_med = med["graph"]
    timeouts = {k: sum(r.get("lockstep_timeouts", 0) for r in v) for k, v in runs.items()}

    def per_rep(num, den):  # a ratio per repetition (the two measured back to back)
        return [a["it_per_s"] / b["it_per_s"] for a, b in zip(runs[num], runs[den])]

    ratios = [p["it_per_s"] / g["it_per_s"] for g, p in zip(runs["graph"], pure)]
    of_bare = per_rep("graph", "bare")
    of_pattern = per_rep("graph", "pattern")
    single_of_bare = per_rep("graph_single", "bare_single")
    e_speedup = per_rep("graph", "graph_single")
    for key, label, *_ in loops:
        print(f"{label}: median {med[key]:.1f} it/s = {med[key] * TS:.1f}x real time "
              f"(runs {C.spread(r['it_per_s'] for r in runs[key])}); {cpu[key]:.0f} us process "
              f"CPU per iteration" + (f"; lock-step timeouts {timeouts[key]}"
                                      if key in ("graph", "graph_single") else ""))
    print(f"pure cores, one loop: median {p_med:.1f} it/s = {p_med * TS:.0f}x real time "
          f"(runs {C.spread(r['it_per_s'] for r in pure)} it/s)")
    print(f"graph / bare graph, EventsExecutor: {C.median(of_bare):.2f} (per repetition "
          f"{C.spread(of_bare)}); on the SingleThreadedExecutor: {C.median(single_of_bare):.2f} "
          f"(per repetition {C.spread(single_of_bare)}); goal >= 0.70")
    print(f"graph / its own message pattern without the work, EventsExecutor: "
          f"{C.median(of_pattern):.2f} (per repetition {C.spread(of_pattern)})")
    print(f"ratio pure/graph: {p_med / g_med:.1f} (per repetition {C.spread(ratios)}); "
          f"the graph, EventsExecutor / SingleThreadedExecutor: {C.median(e_speedup):.2f}x")
    print("pure loop, median cost per call (us): "
          + ", ".join(f"{k} {v:.1f}" for k, v in breakdown.items()))
    print(f"sanity: final plant temperature graph {runs['graph'][0]['final_temperature']:.2f} "
          f"degC, pure {pure[0]['final_temperature']:.2f} degC")
    if rcl:
        print(f"run_closed_loop itself: {rcl['samples']} samples, {rcl['sim_s']:.0f} s simulated; "
              f"its own wall_time_s (graph build, discovery, loop, drain, shutdown) "
              f"{rcl['wall_s']:.1f} s = {rcl['x_real_time']:.1f}x real time; the whole call "
              f"(also the bag read-back, figure and metrics) {rcl['call_s']:.1f} s = "
              f"{rcl['x_real_time_call']:.1f}x real time")

    rows = [[label, f"{med[key]:.1f}", C.spread(r["it_per_s"] for r in runs[key]),
             f"{med[key] * TS:.1f}x", f"{cpu[key]:.0f}"] for key, label, *_ in loops]
    rows.append(["pure cores in one Python loop (no middleware)", f"{p_med:.1f}",
                 C.spread(r["it_per_s"] for r in pure), f"{p_med * TS:.0f}x",
                 f"{1e6 * C.median(r['cpu_s'] / r['iterations'] for r in pure):.0f}"])
    md = [f"Profile {list(profile.values)} degC, {profile.end:.0f} s simulated "
          f"({round(profile.end / TS)} iterations at Ts = {TS} s); median of {repeats} "
          "repetitions (all loops alternated within each repetition); window = from the first "
          "sample to the last answer (graph build, discovery and bag read-back excluded). The "
          "bare graph: three nodes in a ring (three hops per iteration, as driver -> "
          "calibration -> switching_pi -> driver), Float64, the same QoS, context, executor and "
          "spin loop.", "",
          C.md_table(["loop", "iterations/s (median)", "runs min..max", "x real time",
                      "CPU us/iteration"], rows), "",
          f"- Graph / bare graph (same executor, same repetition): **{C.median(of_bare):.2f}** "
          f"on the EventsExecutor (per repetition {C.spread(of_bare)}), "
          f"**{C.median(single_of_bare):.2f}** on the SingleThreadedExecutor (per repetition "
          f"{C.spread(single_of_bare)}); goals >= 0.70 and >= 150x real time.",
          f"- Graph / its own message pattern without the work (same executor, same "
          f"repetition): **{C.median(of_pattern):.2f}** (per repetition "
          f"{C.spread(of_pattern)}): what the nodes' own work costs beyond the messages the "
          "graph's interface needs per sample (10 deliveries: /clock once, voltage, "
          "temperature, actuator_command and applied_command twice, active_region once; the "
          "bare ring has 3).",
          f"- Ratio pure/graph: **{p_med / g_med:.1f}** (per repetition {C.spread(ratios)}); "
          f"lock-step timeouts in the graph runs: {timeouts['graph']} (EventsExecutor), "
          f"{timeouts['graph_single']} (SingleThreadedExecutor).",
          f"- The graph, EventsExecutor / SingleThreadedExecutor: **{C.median(e_speedup):.2f}x** "
          f"(per repetition {C.spread(e_speedup)}).",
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
            "graph_cpu_us_per_it": cpu["graph"], "pure_it_per_s": p_med,
            "pure_x_real_time": p_med * TS, "ratio": p_med / g_med, "ratios": ratios,
            "graph_of_bare": C.median(of_bare), "graph_of_pattern": C.median(of_pattern),
            "single_graph_of_bare": C.median(single_of_bare),
            "lockstep_timeouts": timeouts["graph"], "breakdown_us": breakdown,
            "medians_it_per_s": med, "cpu_us_per_it": cpu,
            "single_executor_it_per_s": med["graph_single"],
            "events_executor_speedup": C.median(e_speedup),
            "runs": runs, "run_closed_loop": rcl, "pure_runs": pure,
            "markdown": "\n".join(md)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="short profile, 3 repetitions")
    p.add_argument("--repeats", type=int, default=None, help="repetitions (default 5; quick 3)")
    p.add_argument("--what-if", action="store_true",
                   help="also the graph with lean nodes, on both executors")
    args = p.parse_args(argv)
    run(args.quick, args.repeats, args.what_if)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
