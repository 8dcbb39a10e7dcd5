"""Minimal reproduction: do rclpy's EventsExecutor timers tick as often as they should?

N timers at 10 Hz spun by one executor for a window; each timer's ticks are counted and
compared with the ticks due over the window (window x 10 per timer); a gap between two ticks
of one timer longer than 1.5 periods is a *late/skipped* tick (rcl skips a tick that is more
than a period late). Variants, each on ``rclpy.experimental.EventsExecutor`` and, for
comparison, on ``SingleThreadedExecutor``:

* ``one clock``: all N timers on one node, on the node's clock (wall time): one rcl clock;
* ``own steady clock``: each timer on its own ``Clock(clock_type=STEADY_TIME)`` object, as the
  PT326 nodes create their diagnostics / watchdog timers (one rcl clock per timer);
* ``node per timer``: N nodes with one timer each on its node's clock, as N benches' drivers
  are (one rcl clock per node; the EventsExecutor keeps one timer thread per clock);
* ``work``: as ``one clock`` but each callback burns ``--work-ms`` of CPU (a busy loop), so
  the executor thread is busy part of the time;
* ``sim time``: as ``one clock`` but the node has ``use_sim_time`` and a thread publishes
  /clock, 0.01 s of simulated time every 1 ms of wall time (simulated time at about 10x), as a
  lock-step driver does; ticks are counted against the simulated time that passed (each /clock
  message is a clock jump, which the EventsExecutor's timer manager handles by re-evaluating
  the timers).

Per tick, its lateness: how long after its ideal time t_first + k T it ran (T = 0.1 s); and
whether it ran *before* its timer was due (right after the call, rcl has moved the next call to
due time + T, so more than T left until it means an early call: a timer dispatched twice, as the
EventsExecutor's timer manager can do if it re-evaluates the timers before a posted dispatch has
run; an early tick, a gap under half a period, can also be a late tick followed by an on-time
one).

Bare 10 Hz sleep loops pinned to each CPU (bench/_sleep_baseline.py) run in the same window:
a late tick that overlaps one of their stalls (> 20 ms late) is the machine's, not the
executor's.

    .venv/bin/python bench/events_executor_timers.py [--ns 1 8 32 100] [--window 10]
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _common as C
from _sleep_baseline import SleepBaseline, overlaps

PERIOD = 0.1


def run_case(executor_name: str, variant: str, n: int, window: float, work_ms: float) -> dict:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
    rclpy.init(context=context, domain_id=int(os.environ.get("ROS_DOMAIN_ID", "45")),
               signal_handler_options=SignalHandlerOptions.NO)
    if executor_name == "events":
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=context)
    else:
        executor = SingleThreadedExecutor(context=context)
    from rclpy.parameter import Parameter

    sim = variant == "sim time"
    node = Node("timers", context=context,
                parameter_overrides=[Parameter("use_sim_time", value=True)] if sim else None)
    executor.add_node(node)
    clock_thread = None
    if sim:
        from rosgraph_msgs.msg import Clock as ClockMsg

        from pt326_driver.ros.node_tools import CLOCK_QOS

        clock_node = Node("clock_source", context=context)
        clock_pub = clock_node.create_publisher(ClockMsg, "/clock", CLOCK_QOS)
        sim_ns = [0]

        def publish_clock():
            while not stop.is_set() and context.ok():
                sim_ns[0] += 10_000_000
                msg = ClockMsg()
                msg.clock.sec, msg.clock.nanosec = divmod(sim_ns[0], 1_000_000_000)
                clock_pub.publish(msg)
                time.sleep(0.001)

        clock_thread = threading.Thread(target=publish_clock, daemon=True)
    nodes = [node]
    if variant == "node per timer":
        nodes += [Node(f"timers{i}", context=context) for i in range(1, n)]
        for extra in nodes[1:]:
            executor.add_node(extra)
    ticks: list[list[float]] = [[] for _ in range(n)]
    recording = [False]
    pc = time.perf_counter

    def now():
        return node.get_clock().now().nanoseconds * 1e-9 if sim else pc()

    premature = [0]  # callbacks that ran before their timer was due: dispatched twice

    def make_cb(i):
        def cb():
            if recording[0]:
                ticks[i].append(now())
                # after rcl_timer_call the next call is (due time) + T; more than T ahead
                # means this call came before its due time
                left = timers[i].time_until_next_call()
                if left is not None and left > PERIOD * 1e9 + 1e6:
                    premature[0] += 1
            if work_ms > 0:
                end = pc() + work_ms * 1e-3
                while pc() < end:
                    pass
        return cb

    timers = []
    for i in range(n):
        clock = Clock(clock_type=ClockType.STEADY_TIME) if variant == "own steady clock" else None
        owner = nodes[i] if variant == "node per timer" else node
        timers.append(owner.create_timer(PERIOD, make_cb(i), clock=clock))
    # spin in a thread; warm up 1 s, then the window
    stop = threading.Event()

    def spin():
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    if clock_thread is not None:
        clock_thread.start()
    time.sleep(1.0)
    baseline = SleepBaseline.start()
    cpu0 = time.process_time()
    t0, w0 = now(), pc()
    recording[0] = True
    time.sleep(window)
    recording[0] = False
    t1, w1 = now(), pc()
    cpu = time.process_time() - cpu0
    stalls = baseline.stop()
    stop.set()
    th.join(timeout=5.0)
    if clock_thread is not None:
        clock_thread.join(timeout=5.0)
        clock_node.destroy_node()
    for nd in nodes:
        for t in list(nd.timers):
            nd.destroy_timer(t)
        executor.remove_node(nd)
        nd.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)

    expected = round((t1 - t0) / PERIOD) * n
    doubles = sum(1 for tt in ticks for a, b in zip(tt, tt[1:]) if b - a < 0.5 * PERIOD)
    got = sum(len(t) for t in ticks)
    gaps = []  # (start, end) of each gap > 1.5 periods
    for tt in ticks:
        gaps += [(a, b) for a, b in zip(tt, tt[1:]) if b - a > 1.5 * PERIOD]
    # (in simulated time the stall intervals do not apply)
    in_stall = 0 if sim else sum(1 for gap in gaps if overlaps(gap, stalls["stalls"]))
    never = sum(1 for tt in ticks if not tt)
    lateness = []
    for tt in ticks:
        if tt:
            lateness += [t - (tt[0] + PERIOD * round((t - tt[0]) / PERIOD)) for t in tt]
    lateness = [max(0.0, v) for v in lateness]
    worst = max((b - a for a, b in gaps), default=0.0)
    return {"executor": executor_name, "variant": variant, "n": n, "expected": expected,
            "ticks": got, "missing": expected - got, "late_gaps": len(gaps),
            "late_gaps_in_stall": in_stall, "early_ticks": doubles,
            "premature_calls": premature[0], "timers_never_ticked": never,
            "worst_gap_ms": 1e3 * worst, "cpu_pct": 100 * cpu / (w1 - w0),
            "lateness_p50_ms": 1e3 * C.percentile(lateness, 50),
            "lateness_p99_ms": 1e3 * C.percentile(lateness, 99),
            "machine_stalls": stalls["stall_count"]}


def _table(rows: list[dict]) -> str:
    return C.md_table(
        ["executor", "variant", "N", "ticks / expected", "missing", "gaps > 1.5 T (in a stall)",
         "early ticks < 0.5 T", "called before due", "worst gap ms", "never ticked",
         "lateness p50 / p99 ms",
         "CPU %", "machine stalls"],
        [[r["executor"], r["variant"], r["n"], f"{r['ticks']} / {r['expected']}", r["missing"],
          f"{r['late_gaps']} ({r['late_gaps_in_stall']})", r["early_ticks"],
          r["premature_calls"],
          f"{r['worst_gap_ms']:.0f}", r["timers_never_ticked"],
          f"{r['lateness_p50_ms']:.2f} / {r['lateness_p99_ms']:.2f}", f"{r['cpu_pct']:.1f}",
          r["machine_stalls"]] for r in rows])


def sweep(ns, window: float, work_ms: float, variants, executors) -> list[dict]:
    rows = []
    for variant in variants:
        for n in ns:
            for ex in executors:
                r = run_case(ex, variant, n, window, work_ms if variant == "work" else 0.0)
                rows.append(r)
                print(f"{ex:7s} {variant:17s} N={n:4d}: ticks {r['ticks']:6d} / expected "
                      f"{r['expected']:6d} (missing {r['missing']:5d}); gaps > 1.5 periods "
                      f"{r['late_gaps']:4d} ({r['late_gaps_in_stall']} in a machine stall), "
                      f"early (< 0.5 periods) {r['early_ticks']}, called before due "
                      f"{r['premature_calls']}, "
                      f"worst {r['worst_gap_ms']:.0f} ms; timers that never ticked "
                      f"{r['timers_never_ticked']}; lateness p50/p99 {r['lateness_p50_ms']:.2f}/"
                      f"{r['lateness_p99_ms']:.2f} ms; CPU {r['cpu_pct']:.1f} %; machine stalls "
                      f"{r['machine_stalls']}", flush=True)
    return rows


def run(quick: bool = False) -> dict:
    """For bench/run_all.py: N = 1, 10, 50 (quick: 1, 10), 5 s windows (quick: 3 s)."""
    m = C.print_header("EventsExecutor timer ticks: N timers at 10 Hz, ticks counted", quick)
    ns, window = ((1, 10), 3.0) if quick else ((1, 10, 50), 5.0)
    rows = sweep(ns, window, 1.0, ["one clock", "node per timer", "work", "sim time"],
                 ["events", "single"])
    md = (f"N timers at 10 Hz on one executor for {window:.0f} s windows (`work`: 1 ms of CPU "
          "per callback; `sim time`: driven by /clock at about 10x). A tick missing or a gap "
          "over 1.5 periods outside a machine stall would be the executor's; see "
          "docs/performance.md for the diagnosis.\n\n" + _table(rows))
    return {"name": "events_executor_timers", "machine": m, "rows": rows, "markdown": md}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--ns", type=int, nargs="+", default=[1, 8, 32, 100])
    p.add_argument("--window", type=float, default=10.0)
    p.add_argument("--work-ms", type=float, default=1.0,
                   help="CPU burnt per callback in the 'work' variant (default 1 ms)")
    p.add_argument("--variants", nargs="+",
                   default=["one clock", "own steady clock", "node per timer", "work",
                            "sim time"])
    p.add_argument("--executors", nargs="+", default=["events", "single"])
    args = p.parse_args(argv)
    C.print_header("EventsExecutor timer ticks: N timers at 10 Hz, ticks counted", False)
    rows = sweep(args.ns, args.window, args.work_ms, args.variants, args.executors)
    print()
    print(_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
