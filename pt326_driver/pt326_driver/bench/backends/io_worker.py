"""Calls on one device handle, each with a deadline: one worker thread per handle. No ROS.

A hidapi ``write()`` is a synchronous USB transfer that the kernel lets block for up to 5 s
(hidraw: ``USB_CTRL_SET_TIMEOUT`` in usbhid) or 1 s (hidapi's libusb backend); a device that
is plugged but hung holds the caller that long, and the driver's heater logic with it. So every
call on a handle runs on that handle's own worker thread, and the caller waits at most the
deadline: a call that misses it raises :class:`DeadlineMissed` (a
:class:`~.base.BackendError`, so the driver takes its fault path) and the worker is
*abandoned*: it takes no new call, finishes the stuck one whenever the kernel lets it, then
runs the clean-up it was given (:meth:`IoWorker.finish`) and ends.

Why the clean-up runs on the worker and nowhere else: cython-hidapi releases the GIL inside
``write``/``read`` and its ``close()`` frees the C handle without waiting for them, so closing
a handle from another thread while a call is stuck in it would free memory still in use. The
handle is only ever touched by its own worker, in order.
"""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

from pt326_driver.bench.backends.base import BackendError


class DeadlineMissed(BackendError):
    """A device call took longer than its deadline; the handle has been given up."""


class IoWorker:
    """One thread that runs, in order, every call on one device handle."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.stuck_in: str | None = None  # what the call that missed its deadline was doing
        self._tasks: queue.SimpleQueue = queue.SimpleQueue()
        self._finishing = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    @property
    def abandoned(self) -> bool:
        return self.stuck_in is not None

    @property
    def alive(self) -> bool:
        """The thread still runs (a stuck call, or the clean-up after it)."""
        return self._thread.is_alive()

    def call(self, fn: Callable[[], Any], deadline: float, what: str) -> Any:
        """``fn()`` on the worker: its result or its exception, or :class:`DeadlineMissed`
        after ``deadline`` seconds (the worker is then abandoned)."""
        if self.abandoned or self._finishing:
            raise DeadlineMissed(f"{self.name}: the handle was given up (stuck in "
                                 f"{self.stuck_in or 'its clean-up'})")
        done = threading.Event()
        outcome: dict[str, Any] = {}

        def task() -> None:
            try:
                outcome["result"] = fn()
            except BaseException as exc:
                outcome["error"] = exc
            finally:
                done.set()

        self._tasks.put(task)
        if not done.wait(deadline):
            self.stuck_in = what
            raise DeadlineMissed(f"{what} did not complete within {deadline * 1000:.0f} ms")
        if "error" in outcome:
            raise outcome["error"]
        return outcome["result"]

    def finish(self, last: Callable[[], None] | None = None) -> None:
        """Run ``last`` after whatever is running (errors ignored), then end the thread.
        Never waits: after a missed deadline ``last`` runs when the stuck call returns."""
        if self._finishing:
            return
        self._finishing = True
        if last is not None:
            self._tasks.put(lambda: _quietly(last))
        self._tasks.put(None)

    def join(self, timeout: float) -> bool:
        """Wait up to ``timeout`` s for the thread to end (tests, shutdown); True if it did."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def _run(self) -> None:
        while True:
            task = self._tasks.get()
            if task is None:
                return
            task()
            del task  # holds the caller's objects (the device) while the queue is empty


def _quietly(fn: Callable[[], None]) -> None:
    try:
        fn()
    except Exception:
        pass


__all__ = ["DeadlineMissed", "IoWorker"]
