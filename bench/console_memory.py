"""Does the fleet console's memory stay bounded once its history window is full?

The console's hub, the fleet rounds and the server's fleet frames, driven on a fake clock
without ROS or a network: 30 benches at 10 Hz, each node's diagnostics once a second, 3 fleet
viewers on the 0.1 s beat, a ``--window`` s history. After the window has filled, the Python
memory traced (``tracemalloc``) and the number of live objects each minute of simulated time,
and the allocation sites that grew most. A soak's RSS (``bench/fleet_soak.py``) cannot tell
objects kept from the allocator touching memory it had reserved; this can.

    .venv/bin/python bench/console_memory.py [--window 20] [--minutes 6]
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import sys
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from pt326_control.console.access import AccessPolicy
from pt326_control.console.health import Status
from pt326_control.console.hub import ConsoleHub
from pt326_control.console.server import ConsoleServer, FleetRound, Viewer

import _common  # noqa: F401  (the packages on the path)

BENCHES, VIEWERS, TICK = 30, 3, 0.05


class _Socket:
    frames = 0

    async def send_str(self, text: str) -> None:
        _Socket.frames += 1


class Lab:
    """A lab's traffic into the hub, 50 ms a tick, on a fake clock."""

    def __init__(self, window_s: float) -> None:
        self.now = 1000.0
        self.hub = ConsoleHub(span_s=window_s, clock=lambda: self.now)
        self.server = ConsoleServer(self.hub, AccessPolicy("127.0.0.1"))
        self.viewers = [Viewer(_Socket(), None, fleet=True) for _ in range(VIEWERS)]
        self.names = [f"/bench{k + 1}" for k in range(BENCHES)]
        self.ticks = 0
        self.summary_at = 0.0

    def _traffic(self) -> None:
        self.ticks += 1
        self.now += TICK
        t = self.ticks * TICK
        for k, ns in enumerate(self.names):
            if self.ticks % 2 == 0:  # 10 Hz
                self.hub.update(ns, lambda s, k=k: s.on_temperature(t, 40.0 + k, self.now))
            if self.ticks % 20 == k % 20:  # each node's diagnostics once a second
                for node in ("driver", "calibration", "switching_pi"):
                    st = Status(f"{ns}/{node}", f"{ns.strip('/')} {node}", 0, "sampling",
                                {"host": "lab-pc", "setpoint_degC": "45.0", "region": "2",
                                 "tripped": "False"}, self.now)
                    self.hub.update(ns, lambda s, st=st: s.on_status(st))

    async def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / TICK))):
            self._traffic()
            if self.ticks % 2 == 0:  # the fleet beat, 0.1 s
                shared = FleetRound(self.hub, self.now - self.summary_at >= 0.5 - 1e-3)
                if shared.summary_due:
                    self.summary_at = self.now
                for v in self.viewers:
                    await self.server._send_fleet(v, self.now, shared)


async def measure(window_s: float, minutes: int) -> list[str]:
    lab = Lab(window_s)
    await lab.run(window_s + 10.0)  # the window full
    gc.collect()
    tracemalloc.start(6)
    base = tracemalloc.take_snapshot()
    lines = [f"{BENCHES} benches at 10 Hz, {VIEWERS} fleet viewers, a {window_s:g} s window "
             "(full before the first row); simulated time:", "",
             "| after the window filled | Python memory traced (kB) | live objects | "
             "fleet frames sent |", "|---|---|---|---|"]
    for m in range(minutes):
        await lab.run(60.0)
        gc.collect()
        current, _ = tracemalloc.get_traced_memory()
        lines.append(f"| {m + 1} min | {current / 1e3:.1f} | {len(gc.get_objects())} | "
                     f"{_Socket.frames} |")
    growth = tracemalloc.take_snapshot().compare_to(base, "lineno")[:5]
    lines += ["", "Allocation sites that grew most over the run (net):", ""]
    lines += [f"- {s.traceback.format()[-1].strip()}: {s.size_diff / 1024:+.1f} KiB, "
              f"{s.count_diff:+d} blocks" for s in growth]
    tracemalloc.stop()
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--window", type=float, default=20.0, help="history window, s")
    p.add_argument("--minutes", type=int, default=6, help="simulated minutes after it filled")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    lines = asyncio.run(measure(args.window, args.minutes))
    print("\n".join(lines))
    print(f"\n(wall {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
