"""One orderly stop for every node process: Ctrl-C, SIGTERM, ``ros2 launch`` and its second SIGINT.

rclpy's own signal handler shuts the ROS context down from a thread of its own while the main
thread may still be cleaning up, so a node that writes 0 V and logs it on the way out races it
(``rcl_shutdown already called``, a lost log line), and the default SIGINT handler raises
KeyboardInterrupt wherever the main thread happens to be (a second Ctrl-C inside
``destroy_node``). Here the process keeps the signals to itself, and the stop runs in one
order, in the main thread, each step safe to run twice and tried even if an earlier one
failed::

    signal          -> a stop request (a flag; nothing is torn down in the handler)
    stop spinning   -> the spin loop sees the flag within POLL_S and returns
    linger          -> a node that closes last (a recorder: ``ready_to_stop()``) spins on
                       until the nodes it records have stopped, at most LINGER_S
    stop timers     -> every timer of the node cancelled: no callback after this
    node.shutdown() -> the node's own last words: the driver writes 0 V, confirms it and says so
    destroy         -> the node is removed from the executor and destroyed
    ROS shutdown    -> the context is shut down (by this code only: nothing races it)

Signals that arrive during the stop are counted and ignored (no KeyboardInterrupt, no
traceback), and once it has run they are ignored until the process exits. Only when a
callback never returns (the flag cannot be seen) does a third signal
raise KeyboardInterrupt inside it, so a stuck process can still be stopped, and the same
stop then runs.
"""

from __future__ import annotations

import signal
import sys
import threading
import time

#: Longest the spin loop waits before it looks at the stop flag again (s).
POLL_S = 0.1
#: Signals before a stuck spin loop is interrupted by force.
FORCE_AFTER = 3
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Longest a node that closes last waits for the others after a stop signal (s): under
#: ``ros2 launch`` every process gets the SIGINT at once, and a recorder that closed at once
#: would miss the driver's final 0 V; launch escalates to SIGTERM after 5 s.
LINGER_S = 3.0


class StopSignals:
    """SIGINT and SIGTERM as a stop request, from :meth:`install` until :meth:`restore`."""

    def __init__(self) -> None:
        self.received: list[str] = []
        self.stopping = False  # set when the stop sequence begins: never raise after that
        self._previous: dict[int, object] = {}

    @property
    def requested(self) -> str | None:
        """The name of the first signal received, or None."""
        return self.received[0] if self.received else None

    def install(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def restore(self) -> None:
        """The handlers from before :meth:`install` (for a caller that goes on living)."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def ignore_from_now(self) -> None:
        """The stop has run and the process is about to exit: ignore SIGINT and SIGTERM for
        good. (A Python handler would be reset to the default one while the interpreter
        finalises, and a late second Ctrl-C would then kill the process with status -2;
        SIG_IGN is kept to the end.)"""
        self.stopping = True
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                signal.signal(sig, signal.SIG_IGN)
        self._previous.clear()

    def _on_signal(self, signum, _frame) -> None:
        self.received.append(signal.Signals(signum).name)
        if len(self.received) >= FORCE_AFTER and not self.stopping:
            raise KeyboardInterrupt  # the spin loop is stuck in a callback: break out of it


def spin_until_stopped(executor, context, stop: StopSignals, done=lambda: False) -> None:
    """Spin until a stop signal, ROS shut down from elsewhere, or ``done()``."""
    while stop.requested is None and context.ok() and not done():
        executor.spin_once(timeout_sec=POLL_S)


def linger(executor, context, node, timeout: float = LINGER_S) -> bool:
    """After a stop signal: keep spinning a node that has ``ready_to_stop()`` (a recorder)
    until it is ready (the nodes it waits for have stopped) or ``timeout``; True if ready.
    A node without it stops at once."""
    ready = getattr(node, "ready_to_stop", None)
    if ready is None:
        return True
    deadline = time.monotonic() + timeout
    while context.ok() and not ready():
        if time.monotonic() > deadline:
            return False
        executor.spin_once(timeout_sec=POLL_S / 2)
    return True


def driver_exit_line(returncode: int | None) -> str:
    """The one line a bench says when its driver exits and it stops as a whole (the launch
    file, and whatever else runs a driver beside other nodes)."""
    if returncode is not None and returncode < 0:
        name = signal.Signals(-returncode).name if -returncode in signal.valid_signals() \
            else f"signal {-returncode}"
        return (f"the driver was killed by {name}: stopping the whole bench; it could not "
                "write 0 V, so switch the heater off at the bench")
    why = "" if returncode in (0, None) else " (its error line above says why)"
    return (f"the driver exited with status {returncode}{why}: stopping the whole bench, no "
            "node runs on without it")


def driver_failure_line(exc: BaseException) -> str:
    """The one line when a driver that runs inside a process dies of an exception (its
    callback raised): the process stops its whole graph, the driver's stop first (0 V)."""
    return (f"the driver failed ({type(exc).__name__}: {exc}): stopping the whole bench, "
            "the driver's stop first (0 V)")


def raised_by(exc: BaseException, *objects) -> bool:
    """True if ``exc`` was raised inside a method of one of ``objects`` (a frame of its
    traceback has one of them as ``self``): which node of an in-process graph died."""
    ids = {id(o) for o in objects}
    tb = exc.__traceback__
    while tb is not None:
        if id(tb.tb_frame.f_locals.get("self")) in ids:
            return True
        tb = tb.tb_next
    return False


def stop_node(node, executor=None) -> list[str]:
    """The stop sequence for one node (see the module's docstring); returns one line per step
    that failed (empty: all done). Safe to call twice: done steps are not repeated."""
    done = node.__dict__.setdefault("_pt326_stop_steps", set())
    problems: list[str] = []

    def step(name, action) -> None:
        if name in done:
            return
        try:
            action()
            done.add(name)
        except Exception as exc:
            problems.append(f"{name}: {type(exc).__name__}: {exc}")

    def cancel_timers():
        for timer in list(node.timers):
            timer.cancel()

    def last_words():
        shutdown = getattr(node, "shutdown", None)
        if shutdown is not None:
            shutdown()

    def destroy():
        if executor is not None:
            executor.remove_node(node)
        node.destroy_node()

    step("stop timers", cancel_timers)
    step("node shutdown", last_words)
    step("destroy", destroy)
    return problems


def shut_down_ros(context, executor=None) -> None:
    """Stop the executor, then the context (a no-op when already down). The process's default
    context is shut down through rclpy, which replaces it with a fresh one: a later
    ``rclpy.init()`` in the same process (a test, a notebook) then starts ROS again instead of
    failing with "Context.init() must only be called once"."""
    if executor is not None:
        executor.shutdown()
    import rclpy  # here: the module stays importable without ROS (its pure parts)

    if context is rclpy.get_default_context():
        rclpy.try_shutdown()
    else:
        context.try_shutdown()


def report(problems: list[str], stop: StopSignals) -> None:
    """Say what went wrong in the stop, and which extra signals were ignored (stderr)."""
    for line in problems:
        print(f"error while stopping: {line}", file=sys.stderr, flush=True)
    extra = stop.received[1:]
    if extra:
        print(f"(received {', '.join(extra)} while stopping: ignored, the stop ran to the end)",
              file=sys.stderr, flush=True)
