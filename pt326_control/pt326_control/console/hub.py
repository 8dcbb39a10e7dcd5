"""Where the node (its executor's thread) and the web server (its event loop's thread) meet.

Plain Python; no ROS. The node writes messages into the benches' states and wakes the server;
the server reads views and rows, and hands controls to the node's :class:`ControlPort`, which
runs them on the executor's thread and answers through a ``concurrent.futures.Future``.
One lock keeps the two threads apart; nothing slow runs under it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future
from typing import Protocol

from pt326_control.console.bench_state import BenchState
from pt326_control.console.fleet import fleet, tile_points
from pt326_control.console.instructor import bench_limits_of
from pt326_control.profile_limits import BenchLimits


class ControlPort(Protocol):
    def submit(self, kind: str, bench: str, value) -> Future:
        """Run a control ('setpoint', 'parameters', 'reset_trip', 'record') for a bench;
        the future's result is (ok: bool, message: str)."""


class ConsoleHub:
    def __init__(self, span_s: float = 900.0, clock: Callable[[], float] = time.time) -> None:
        self.span_s, self.clock = span_s, clock
        self.lock = threading.Lock()
        self._benches: dict[str, BenchState] = {}
        self._listeners: list[Callable[[], None]] = []
        self.controls: ControlPort | None = None
        self._viewed: dict[object, str] = {}  # a bench view (its key) -> the bench it shows
        self.viewed_version = 0

    # ---- the node's side ----------------------------------------------------------------
    def update(self, namespace: str, change: Callable[[BenchState], object],
               wake: bool = False):
        """Apply ``change`` to the bench's state (created on first use) under the lock."""
        with self.lock:
            state = self._benches.get(namespace)
            if state is None:
                state = self._benches[namespace] = BenchState(namespace, self.span_s)
            result = change(state)
        if wake:
            self.wake()
        return result

    def wake(self) -> None:
        for listener in list(self._listeners):
            listener()

    def add_listener(self, listener: Callable[[], None]) -> None:
        self._listeners.append(listener)

    def remove_listener(self, listener: Callable[[], None]) -> None:
        if listener in self._listeners:
            self._listeners.remove(listener)

    def viewed(self) -> set[str]:
        """The benches some bench view shows now (the node subscribes to all their topics)."""
        with self.lock:
            return set(self._viewed.values())

    # ---- the server's side --------------------------------------------------------------
    def view_opened(self, key, bench: str | None) -> None:
        """A bench view (``key``) shows ``bench`` now (None: it closed)."""
        with self.lock:
            if bench is None:
                self._viewed.pop(key, None)
            else:
                self._viewed[key] = bench
            self.viewed_version += 1

    def benches(self) -> list[str]:
        with self.lock:
            return sorted(self._benches)

    def view(self, namespace: str) -> dict | None:
        with self.lock:
            state = self._benches.get(namespace)
            return None if state is None else state.view(self.clock())

    def rows_after(self, namespace: str, seq: int) -> tuple[list[list], int]:
        """The ready rows after ``seq`` in wire form, and the new cursor."""
        with self.lock:
            state = self._benches.get(namespace)
            if state is None:
                return [], seq
            rows = state.window.ready_after(seq, self.clock())
        return [r.wire() for r in rows], (rows[-1].seq if rows else seq)

    def fleet(self) -> dict:
        """Every bench's summary (``GET /api/fleet``)."""
        with self.lock:
            return fleet(list(self._benches.values()), self.clock())

    def tile_points(self, namespace: str, seq: int, last_t: float | None
                    ) -> tuple[list[list], int, float | None]:
        """A bench's new sparkline points after ``seq``, thinned (:func:`.fleet.tile_points`)."""
        with self.lock:
            state = self._benches.get(namespace)
            if state is None:
                return [], seq, last_t
            return tile_points(state.window, seq, last_t, self.clock())

    def limits(self, benches: list[str]) -> dict[str, BenchLimits | None]:
        """Each bench's limits as far as the console knows them (a profile's check)."""
        with self.lock:
            out = {}
            for b in benches:
                state = self._benches.get(b)
                driver = state.health.driver() if state is not None else None
                out[b] = (None if driver is None else
                          bench_limits_of(state.setpoint_limits, driver.values))
            return out

    def submit(self, kind: str, bench: str, value) -> Future:
        if self.controls is None:
            f: Future = Future()
            f.set_result((False, "the console's ROS node is not running"))
            return f
        return self.controls.submit(kind, bench, value)
