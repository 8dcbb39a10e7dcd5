"""The machine's own timing noise: bare 10 Hz loops (no ROS), one pinned to each CPU.

Run beside a real-time benchmark, in the same window, they show how late this machine wakes a
process that only sleeps until the next period (``time.sleep`` to an absolute schedule, kept
like an rcl timer's: a wake-up more than a period behind skips to the next period). Whatever
jitter they see is not the graph's doing. There is one loop per CPU, each pinned to its CPU
(``os.sched_setaffinity``), because on this VM the virtual CPUs stall independently (one was
seen to stall for 20-40 ms every few seconds with the machine idle while the other did not),
and a benchmark's process may run on either.

A **machine stall** is a wake-up of one of these loops more than ``STALL_S`` (20 ms) after its
scheduled time; its interval ``[scheduled, woke]`` is kept. ``time.perf_counter`` is
CLOCK_MONOTONIC on Linux, one clock for every process, so a benchmark can tell whether one of
its missed deadlines overlapped a stall (see :func:`overlaps`).

As a script (``_sleep_baseline.py TS [CPU]``) it loops until SIGTERM/SIGINT, then prints one
JSON line with its wake-ups. From Python: ``b = SleepBaseline.start(); ...; stats = b.stop()``.
"""

from __future__ import annotations

import bisect
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

TS = 0.1
STALL_S = 0.020


def stats_of(wakes: list[list[float]], ts: float = TS) -> dict:
    """Figures of one loop from [[scheduled, woke], ...] (perf_counter seconds)."""
    actual = [w for _, w in wakes]
    periods_ms = [1e3 * (b - a) for a, b in zip(actual, actual[1:])]
    dev = [abs(p - 1e3 * ts) for p in periods_ms]
    late = [w - s for s, w in wakes]
    stalls = [[s, w] for s, w in wakes if w - s > STALL_S]
    return {"periods": len(periods_ms),
            "std_ms": statistics.pstdev(periods_ms) if len(periods_ms) > 1 else float("nan"),
            "max_deviation_ms": max(dev) if dev else float("nan"),
            "over_1_5_Ts": sum(p > 1.5e3 * ts for p in periods_ms),
            "max_lateness_ms": 1e3 * max(late) if late else float("nan"),
            "stall_count": len(stalls), "stalls": stalls}


def union(intervals) -> list[list[float]]:
    """Sorted, disjoint union of intervals."""
    out: list[list[float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def overlaps(interval, stalls) -> bool:
    """True if ``[a, b]`` overlaps one of the (sorted, disjoint) stall intervals."""
    a, b = interval
    i = bisect.bisect_left([s[1] for s in stalls], a)  # first stall ending at or after a
    return i < len(stalls) and stalls[i][0] <= b


class SleepBaseline:
    def __init__(self, procs: dict[int, subprocess.Popen]) -> None:
        self.procs = procs

    @classmethod
    def start(cls, ts: float = TS) -> SleepBaseline:
        procs = {}
        for cpu in sorted(os.sched_getaffinity(0)):
            procs[cpu] = subprocess.Popen(
                [sys.executable, str(Path(__file__).resolve()), str(ts), str(cpu)],
                stdout=subprocess.PIPE, text=True)
        for p in procs.values():
            p.stdout.readline()  # "ready": it has started sleeping
        return cls(procs)

    def stop(self) -> dict:
        """Merged figures: the worst CPU's jitter, every CPU's stalls (their union in
        ``stalls``), and each CPU's own figures in ``per_cpu``."""
        per_cpu = {}
        for cpu, p in self.procs.items():
            p.send_signal(signal.SIGTERM)  # our own child, by its pid
            out, _ = p.communicate(timeout=10)
            per_cpu[cpu] = stats_of(json.loads(out.strip().splitlines()[-1])["wakes"])
        cpus = list(per_cpu.values())
        return {"cpus": len(cpus), "periods": min(c["periods"] for c in cpus),
                "std_ms": max(c["std_ms"] for c in cpus),
                "max_deviation_ms": max(c["max_deviation_ms"] for c in cpus),
                "over_1_5_Ts": sum(c["over_1_5_Ts"] for c in cpus),
                "max_lateness_ms": max(c["max_lateness_ms"] for c in cpus),
                "stall_count": sum(c["stall_count"] for c in cpus),
                "stalls_per_cpu": {k: c["stall_count"] for k, c in per_cpu.items()},
                "stalls": union(s for c in cpus for s in c["stalls"])}


def main() -> int:
    ts = float(sys.argv[1]) if len(sys.argv) > 1 else TS
    if len(sys.argv) > 2:
        os.sched_setaffinity(0, {int(sys.argv[2])})
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    wakes = []
    print("ready", flush=True)
    nxt = time.perf_counter()
    while not stop:
        nxt += ts
        now = time.perf_counter()
        if nxt < now - ts:  # more than a period behind: skip, as an rcl timer does
            nxt += ts * int((now - nxt) / ts)
        time.sleep(max(0.0, nxt - now))
        wakes.append([nxt, time.perf_counter()])
    print(json.dumps({"wakes": wakes}), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
