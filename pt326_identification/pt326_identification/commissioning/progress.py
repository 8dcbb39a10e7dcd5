"""The progress line of ``commission``: phase, elapsed and remaining bench time, temperature,
wall time; one line per report, or on a terminal in real time one line rewritten."""

from __future__ import annotations

import sys
import time

PHASES = ("pre-checks", "experiment", "identification", "twin", "tuning", "verification",
          "deploy", "report")


class Progress:
    """One line per report: phase, elapsed and remaining, temperature; on a terminal in
    real time, one line rewritten."""

    def __init__(self, real_time: bool, stream=None) -> None:
        self.stream = stream or sys.stdout
        self.live = real_time and self.stream.isatty()
        self.started = time.monotonic()
        self.phase, self.end, self.next = "", 0.0, 0.0
        self.last_line = ""  # the last progress line, spaces collapsed (the console's status)

    def begin(self, index: int, end_s: float = 0.0) -> None:
        self.phase = f"[{index + 1}/{len(PHASES)} {PHASES[index]}]"
        self.end, self.next = end_s, 0.0
        self.line(0.0, None, force=True)

    def line(self, t: float, temperature: float | None, force: bool = False) -> None:
        if not force and t + 1e-9 < self.next:
            return
        every = self.end / 10 if self.end else (1.0 if self.live else 10.0)  # a hold: 10 s
        self.next = t + max(every, 1.0)
        left = f"{max(self.end - t, 0.0):5.0f} s left" if self.end else ""
        temp = "" if temperature is None else f"  {temperature:5.1f} degC"
        text = (f"{self.phase:<22} bench {t:6.1f} s  {left}{temp}  "
                f"(wall {time.monotonic() - self.started:5.1f} s)")
        self.last_line = " ".join(text.split())
        print(("\r" if self.live else "") + text, end="" if self.live else "\n",
              file=self.stream, flush=True)

    def say(self, text: str) -> None:
        if self.live:
            print(file=self.stream)
        print(f"  {text}", file=self.stream, flush=True)
