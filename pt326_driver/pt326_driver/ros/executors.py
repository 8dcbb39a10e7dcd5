"""Which rclpy executor spins the PT326 nodes: one choice for every process.

``events`` (the default where rclpy has it) is ``rclpy.experimental.EventsExecutor``: no wait
set, each message or timer is one event handled in C++, so a bench costs a few percent of a
core and the lock-step main job runs far faster (docs/performance.md). ``single`` is rclpy's
``SingleThreadedExecutor``, which rebuilds a wait set of every entity of every node at each
wake-up; it stays selectable (older Jazzy rclpy releases have no EventsExecutor, and it is the
reference the EventsExecutor is checked against).

Chosen by the caller, else by the environment variable ``PT326_EXECUTOR`` (``events`` or
``single``), else ``events`` when importable.

Timers on the EventsExecutor: every rcl clock that carries timers gets a manager (and a thread)
of its own, which rescans all its timers at each wake-up and prints a warning to stdout for
every timer from the eighth on; so each node keeps its wall-time timers on one steady clock of
its own, two at most (docs/performance.md). Ticks are not trusted: the real-time sampling tick
reads the steady clock and counts the sample periods that went by unticked
(``BenchLoop.step``), so a lost tick is counted and reported, never silent.
"""

from __future__ import annotations

import io
import os
import sys

from rclpy.executors import SingleThreadedExecutor

ENV = "PT326_EXECUTOR"
KINDS = ("events", "single")


def events_available() -> bool:
    try:
        from rclpy.experimental import EventsExecutor  # noqa: F401
    except ImportError:
        return False
    return True


def executor_kind(kind: str | None = None) -> str:
    """The executor to use: ``kind``, else $PT326_EXECUTOR, else events where rclpy has it.
    Raises ValueError for an unknown name or for events where rclpy has none."""
    chosen = kind or os.environ.get(ENV, "").strip() or None
    if chosen is None:
        return "events" if events_available() else "single"
    if chosen not in KINDS:
        source = "executor" if kind else f"${ENV}"
        raise ValueError(f"{source} must be one of {', '.join(KINDS)}, got {chosen!r}")
    if chosen == "events" and not events_available():
        raise ValueError("this rclpy has no rclpy.experimental.EventsExecutor (it came with "
                         f"rclpy 7.1.4 in Jazzy); use {ENV}=single")
    return chosen


def make_executor(context, kind: str | None = None):
    """A new executor of :func:`executor_kind` ``(kind)`` on ``context``."""
    if executor_kind(kind) == "events":
        return _events_executor(context)
    return SingleThreadedExecutor(context=context)


def _events_executor(context):
    """rclpy's factory enables ``faulthandler`` on ``sys.stderr``, which fails when stderr is
    not a file (captured by pytest, a GUI, a notebook): then it is given the process's own."""
    from rclpy.experimental import EventsExecutor

    try:
        return EventsExecutor(context=context)
    except (io.UnsupportedOperation, AttributeError, ValueError):
        if sys.__stderr__ is None:
            raise
        saved, sys.stderr = sys.stderr, sys.__stderr__
        try:
            return EventsExecutor(context=context)
        finally:
            sys.stderr = saved

