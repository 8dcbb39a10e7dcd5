"""A setpoint schedule: piecewise-constant temperature steps in time. Plain Python; no ROS.

Built from step values and durations, or read from a file: CSV with a header
``time_s,setpoint_degC`` (each row: from this time on, this setpoint) or YAML
``{steps: [{time_s: 0, setpoint_degC: 35}, ...], end_s: 500}``.
"""

from __future__ import annotations

import bisect
import csv
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

#: The main job's profile: visits all three regions and comes back (the paper's Figs. 7-8).
PAPER_EXPERIMENT_SETPOINTS = (35.0, 45.0, 55.0, 45.0, 35.0)
PAPER_EXPERIMENT_STEP_S = 100.0


class ProfileError(ValueError):
    """A schedule that cannot be followed; the message says why."""


def step_durations(steps: int, durations, what: str = "setpoints") -> list[float]:
    """One duration for all ``steps``, or one each, as a list of floats."""
    durations = [float(d) for d in durations]
    if len(durations) == 1:
        durations = durations * steps
    if len(durations) != steps:
        raise ProfileError(f"{steps} {what} need 1 or {steps} durations, got {len(durations)}")
    return durations


@dataclass(frozen=True)
class SetpointProfile:
    times: tuple[float, ...]  # start time of each step (s), strictly increasing, first 0
    values: tuple[float, ...]  # setpoint of each step (degC)
    end: float  # time the profile ends (s)

    def __post_init__(self) -> None:
        t, v = self.times, self.values
        if not t or len(t) != len(v):
            raise ProfileError("a profile needs one setpoint per start time, and at least one")
        if not all(math.isfinite(x) for x in (*t, *v, self.end)):
            raise ProfileError("profile times and setpoints must be finite")
        if t[0] != 0.0:
            raise ProfileError(f"the first step must start at 0 s, not {t[0]}")
        if any(b <= a for a, b in zip(t, t[1:])) or self.end <= t[-1]:
            raise ProfileError("step start times must increase and the end must follow them")

    @classmethod
    def from_steps(cls, setpoints, durations) -> SetpointProfile:
        setpoints = [float(s) for s in setpoints]
        if not setpoints:
            raise ProfileError("a profile needs at least one setpoint")
        durations = step_durations(len(setpoints), durations)
        if any(not d > 0 for d in durations):
            raise ProfileError("durations must be positive")
        starts = [0.0]
        for d in durations[:-1]:
            starts.append(starts[-1] + d)
        return cls(tuple(starts), tuple(setpoints), starts[-1] + durations[-1])

    @classmethod
    def from_file(cls, path: str | Path) -> SetpointProfile:
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ProfileError(f"cannot read setpoint profile {path}: {exc}") from exc
        try:
            if path.suffix.lower() == ".csv":
                rows = list(csv.DictReader(text.splitlines()))
                times = [float(r["time_s"]) for r in rows]
                values = [float(r["setpoint_degC"]) for r in rows]
                end = times[-1] + (times[-1] - times[-2] if len(times) > 1 else 60.0)
                return cls(tuple(times), tuple(values), end)
            data = yaml.safe_load(text)
            steps = data["steps"]
            return cls(tuple(float(s["time_s"]) for s in steps),
                       tuple(float(s["setpoint_degC"]) for s in steps), float(data["end_s"]))
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            if isinstance(exc, ProfileError):
                raise
            raise ProfileError(f"{path}: not a setpoint profile ({exc})") from exc

    def value_at(self, t: float) -> float:
        """Setpoint in force at time ``t`` (the last one after the end)."""
        return self.values[max(0, bisect.bisect_right(self.times, t) - 1)]

    @property
    def duration(self) -> float:
        return self.end


def paper_experiment() -> SetpointProfile:
    return SetpointProfile.from_steps(PAPER_EXPERIMENT_SETPOINTS, [PAPER_EXPERIMENT_STEP_S])
