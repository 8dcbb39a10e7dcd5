"""Where commission computes between bench runs. Plain Python; no ROS.

Lock-step: in line (no bench time passes). Real time: in a worker process, while the bench
keeps sampling (:meth:`.pacing.PacedBench.hold_while`): a fit or the tuning search in a thread
of the sampling process would hold its interpreter lock for seconds at a time (measured: a
9.9 s and a 1.4 s gap in a rehearsal with threads), so the samples would miss their
deadlines; a process of its own (started at the beginning, so its imports are done by the
time it is needed, and niced below the sampling process) leaves the sampling alone.

A task is a module-level function and picklable arguments, and (when a progress object is
given: ``begin(index, end_s=0.0)``, ``say(text)``, as commission's ``Progress``) a progress
object as its last argument: in the worker a stand-in that posts those calls back, and the
caller replays them (:meth:`Computer.relay`) between samples. An exception in the task is
raised in the caller (as a RuntimeError with its type and message if it cannot be pickled).
The worker ignores Ctrl-C (the command's process handles it) and is ended with the command.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import queue
import signal
from collections import deque
from collections.abc import Callable
from typing import Any

WORKER_NICENESS = 5


class _PostedProgress:
    """The progress object a task sees in the worker: its calls go back to the caller."""

    def __init__(self, messages) -> None:
        self._messages = messages

    def begin(self, index: int, end_s: float = 0.0) -> None:
        self._messages.put(("begin", (index, end_s)))

    def say(self, text: str) -> None:
        self._messages.put(("say", (text,)))


def _serve(tasks, results) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.nice(WORKER_NICENESS)
    except OSError:
        pass
    import pt326_identification.commissioning.commission  # noqa: F401 - imports now, once
    progress = _PostedProgress(results)  # one queue: the calls arrive before the outcome
    while True:
        task = tasks.get()
        if task is None:
            return
        fn, args, with_progress = task
        try:
            outcome = ("value", fn(*args, progress) if with_progress else fn(*args))
        except Exception as exc:
            outcome = ("error", exc)
        try:
            pickle.dumps(outcome)
        except Exception:
            outcome = ("error", RuntimeError(f"{type(outcome[1]).__name__}: {outcome[1]}"))
        results.put(outcome)


@contextlib.contextmanager
def _sigint_ignored():
    """SIGINT ignored meanwhile (main thread only): a process started then starts with it
    ignored, and Python then installs no KeyboardInterrupt handler in it."""
    try:
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class Computer:
    """In line, or (``separate``) in one worker process; see the module."""

    def __init__(self, separate: bool) -> None:
        self.separate = separate
        self._process = None
        self._calls: deque = deque()  # the worker's progress calls, until relayed
        if separate:
            ctx = multiprocessing.get_context("spawn")
            self._tasks, self._results = ctx.Queue(), ctx.Queue()
            self._process = ctx.Process(target=_serve, name="commission: computing",
                                        args=(self._tasks, self._results), daemon=True)
            with _sigint_ignored():  # inherited: a Ctrl-C while it starts leaves it alone
                self._process.start()

    def call(self, fn: Callable, *args, progress=None) -> Any:
        """``fn(*args)`` (``fn(*args, progress)`` with a progress object): in line, or in the
        worker (waiting without the interpreter lock)."""
        if not self.separate:
            return fn(*args) if progress is None else fn(*args, progress)
        self._tasks.put((fn, args, progress is not None))
        while True:
            try:
                kind, value = self._results.get(timeout=1.0)
            except queue.Empty:
                if not self._process.is_alive():
                    raise RuntimeError("commission's computing process ended "
                                       f"(exit code {self._process.exitcode})") from None
                continue
            if kind in ("value", "error"):
                break
            self._calls.append((kind, value))
        if kind == "error":
            raise value
        return value

    def relay(self, progress) -> None:
        """Replay the worker's progress calls on ``progress`` (call it from one thread)."""
        while self._calls:
            name, args = self._calls.popleft()
            getattr(progress, name)(*args)

    def close(self) -> None:
        if self._process is None:
            return
        process, self._process = self._process, None
        self.separate = False
        if process.is_alive():
            self._tasks.put(None)
            process.join(1.0)
        if process.is_alive():
            process.terminate()
            process.join(1.0)
        for q in (self._tasks, self._results):
            q.cancel_join_thread()
            q.close()


__all__ = ["Computer"]
