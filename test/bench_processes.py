"""Start the project's executables as `ros2 run` does (the virtual environment's console
scripts), each its own process, and wait on what they print: never on fixed sleeps."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def bench_env(offset: int = 0) -> dict:
    """A DDS domain of this test run's own, discovery on this machine only."""
    return dict(os.environ, ROS_DOMAIN_ID=str(1 + (os.getpid() + offset) % 101),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
                RCUTILS_LOGGING_BUFFERED_STREAM="0", RCUTILS_COLORIZED_OUTPUT="0")


class Proc:
    """One executable, its output (stdout and stderr) collected line by line."""

    def __init__(self, exe: str, *args: str, env: dict, cwd: Path | None = None,
                 **popen) -> None:
        """``popen``: more of Popen's arguments (``start_new_session``, ``process_group``)."""
        self.name = exe
        self.lines: list[str] = []
        self._changed = threading.Condition()
        self.proc = subprocess.Popen([str(BIN / exe), *args], env=env, cwd=cwd,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True, **popen)
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self._changed:
                self.lines.append(line.rstrip("\n"))
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    @property
    def output(self) -> str:
        return "\n".join(self.lines)

    def wait_for(self, predicate, timeout: float = 60.0, after: int = 0) -> str:
        """The first line (from index ``after``) for which ``predicate(line)``; AssertionError
        with the output when the process ends or ``timeout`` passes first."""
        deadline = time.monotonic() + timeout
        seen = after
        with self._changed:
            while True:
                for line in self.lines[seen:]:
                    if predicate(line):
                        return line
                seen = len(self.lines)
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and seen == len(self.lines)):
                    raise AssertionError(f"{self.name}: no such line; output:\n{self.output}")
                self._changed.wait(min(left, 0.5))

    def stop(self, sig=signal.SIGINT, timeout: float = 30.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"{self.name} did not stop; output:\n{self.output}") from None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
