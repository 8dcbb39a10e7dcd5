"""Is an input still arriving? Plain Python; no ROS.

A node that only reacts to messages (``calibration`` to ``voltage``) cannot tell "all is well"
from "nothing arrives"; :class:`InputWatch` can: it keeps when the input last came (monotonic
seconds) and says what is wrong when it has not come for ``timeout`` seconds, or never came.
"""

from __future__ import annotations

import math


class InputWatch:
    def __init__(self, what: str, timeout: float, started: float) -> None:
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"the timeout for {what} must be a positive number of seconds")
        self.what, self.timeout = what, timeout
        self.started = started
        self.last: float | None = None

    def seen(self, now: float) -> None:
        self.last = now

    def problem(self, now: float) -> str | None:
        """None while the input arrives; else why the node's status must not say OK."""
        if self.last is None:
            waited = now - self.started
            return (f"no {self.what} yet ({waited:.0f} s since start): is the driver running?"
                    if waited > self.timeout else f"waiting for {self.what}")
        quiet = now - self.last
        if quiet > self.timeout:
            return f"no {self.what} for {quiet:.1f} s (timeout {self.timeout:g} s)"
        return None
