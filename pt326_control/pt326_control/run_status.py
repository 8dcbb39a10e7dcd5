"""The progress line of a closed-loop run, as plain Python (no ROS).

One :class:`LiveStatus` per report (what the bench is doing now), turned into one line by
:func:`status_line`; :class:`Every` says when the next report is due.
"""

from __future__ import annotations

from dataclasses import dataclass

REGION_NAMES = {0: "I", 1: "II", 2: "III"}


@dataclass(frozen=True)
class LiveStatus:
    t: float  # s into the profile
    end: float  # s, the profile's end
    setpoint: float | None = None  # degC, the controller's
    temperature: float | None = None  # degC, the newest sample's
    heater: float = 0.0  # V, what the driver holds on the heater
    region: int | None = None  # 0, 1, 2 = region I, II, III
    note: str = ""  # a trip, a fault, the watchdog: what the operator must know
    clock: str = "time"  # "sim time" in lock-step


def status_line(s: LiveStatus) -> str:
    def degc(v):
        return "  -  " if v is None else f"{v:5.1f}"

    region = REGION_NAMES.get(s.region, "-") if s.region is not None else "-"
    line = (f"  {s.clock} {s.t:6.1f} / {s.end:.0f} s  setpoint {degc(s.setpoint)} degC  "
            f"temperature {degc(s.temperature)} degC  heater {s.heater:5.3f} V  "
            f"region {region:<3}")
    return f"{line}  {s.note}" if s.note else line.rstrip()


class Every:
    """Due every ``period`` (of whatever time it is given), from ``start``."""

    def __init__(self, period: float, start: float = 0.0) -> None:
        self.period, self.next = period, start

    def due(self, now: float) -> bool:
        if now + 1e-9 < self.next:
            return False
        while self.next <= now + 1e-9:
            self.next += self.period
        return True
