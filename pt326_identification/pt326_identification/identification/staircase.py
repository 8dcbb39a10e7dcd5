"""The identification input: a staircase of held heater commands. Plain Python; no ROS.

The paper's experiment (section III): the input goes 0 -> 1 -> 2 -> 3 V (DAQ volts), 60 s
each, sampled at Ts = 0.1 s; each rise is one region's step (Figs. 3-5). Optionally the
staircase comes back down (3 -> 2 -> 1 -> 0 V), which gives each region a second, falling step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pt326_control.setpoint_profile import ProfileError, SetpointProfile, step_durations
from pt326_sim.facts import DAQ_OUTPUT_RANGE, STAIRCASE_INPUTS, STAIRCASE_STEP_TIME

PAPER_LEVELS = STAIRCASE_INPUTS
PAPER_STEP_S = STAIRCASE_STEP_TIME


class StaircaseError(ValueError):
    """A staircase that cannot be run; the message says why."""


@dataclass(frozen=True)
class Staircase:
    levels: tuple[float, ...]  # V, one per stair
    durations: tuple[float, ...]  # s, one per stair
    schedule: SetpointProfile = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "levels", tuple(float(v) for v in self.levels))
        object.__setattr__(self, "durations", tuple(float(d) for d in self.durations))
        if not self.levels or len(self.levels) != len(self.durations):
            raise StaircaseError("a staircase needs one duration per level, and at least one")
        if not all(math.isfinite(v) for v in (*self.levels, *self.durations)):
            raise StaircaseError("levels and durations must be finite numbers")
        if any(d <= 0 for d in self.durations):
            raise StaircaseError("durations must be positive")
        lo, hi = DAQ_OUTPUT_RANGE
        outside = [v for v in self.levels if not lo <= v <= hi]
        if outside:
            raise StaircaseError(f"level(s) {outside} V outside the DAQ output range "
                                 f"{lo}..{hi} V")
        # the timing is a piecewise-constant schedule like a setpoint profile's
        object.__setattr__(self, "schedule", SetpointProfile.from_steps(self.levels,
                                                                        self.durations))

    @classmethod
    def from_levels(cls, levels=PAPER_LEVELS, durations=(PAPER_STEP_S,),
                    down_steps: bool = False) -> Staircase:
        """Levels with one duration for all or one each; ``down_steps`` appends the way back
        (every level but the last again, in reverse)."""
        levels = [float(v) for v in levels]
        if not levels:
            raise StaircaseError("a staircase needs at least one level")
        try:
            durations = step_durations(len(levels), durations, "levels")
        except ProfileError as exc:
            raise StaircaseError(str(exc)) from None
        if down_steps:
            levels += levels[-2::-1]
            durations += durations[-2::-1]
        return cls(tuple(levels), tuple(durations))

    @property
    def starts(self) -> tuple[float, ...]:
        return self.schedule.times

    @property
    def end(self) -> float:
        return self.schedule.end

    def level_at(self, t: float) -> float:
        """The level in force at ``t`` s from the start (the last level from the end on)."""
        return self.schedule.value_at(t)
