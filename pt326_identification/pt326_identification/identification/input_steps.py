"""The steps of a held input and the regions they belong to (the paper's section III). No ROS.

The input's steps are found (a change of more than ``step_threshold``, by default 2 % of the
input's span; a change spread over consecutive samples is one step) and each is put in the
region of its mid-level ``(u_before + u_after) / 2``, with the region bounds ``b`` (eq. 2:
region I is ``u < b1``, II ``b1 <= u < b2``, III ``u >= b2``). The samples from a step to the
next belong to the step's region.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

ROMAN = ("I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X")
#: A step needs this many samples to be fitted (a shorter piece says nothing about its region).
MIN_STEP_SAMPLES = 10


def region_name(index: int) -> str:
    """Region I, II, III, ... as the paper numbers them (index 0 = region I)."""
    return ROMAN[index] if index < len(ROMAN) else str(index + 1)


@dataclass(frozen=True)
class InputStep:
    """A change of the held input at sample ``index``, held until sample ``end``."""

    index: int  # first sample held at the new level
    end: int  # last sample of its data (inclusive): the next step's index, or the last sample
    before: float
    after: float

    @property
    def amplitude(self) -> float:
        return self.after - self.before

    @property
    def mid_level(self) -> float:
        return (self.before + self.after) / 2

    @property
    def samples(self) -> int:
        return self.end - self.index + 1


def find_steps(u, threshold: float | None = None) -> list[InputStep]:
    """The steps of a held input: each change larger than ``threshold`` (default 2 % of the
    input's span). A change spread over consecutive samples counts as one step."""
    u = np.asarray(u, dtype=float)
    span = float(u.max() - u.min()) if len(u) else 0.0
    if span == 0:
        return []
    thr = 0.02 * span if threshold is None else float(threshold)
    changes = np.flatnonzero(np.abs(np.diff(u)) > thr) + 1
    merged = [int(i) for k, i in enumerate(changes) if k == 0 or i != changes[k - 1] + 1]
    steps = []
    for k, i in enumerate(merged):
        end = merged[k + 1] if k + 1 < len(merged) else len(u) - 1
        settle = i
        while settle + 1 < len(u) and settle + 1 <= end and abs(u[settle + 1] - u[settle]) > thr:
            settle += 1  # a ramp over a few samples: the new level is where it stops
        before = float(u[i - 1])
        after = float(np.median(u[settle:end])) if end > settle else float(u[settle])
        steps.append(InputStep(i, end, before, after))
    return steps


def region_of_level(level: float, bounds) -> int:
    """Region index of an input level: I is u < b1, II b1 <= u < b2, ... (as eq. 2)."""
    return bisect.bisect_right(list(bounds), level)


def choose_method(u, threshold: float | None = None) -> str:
    """``steps`` for a staircase-like input (few changes, each held at least 50 samples),
    else ``general``. ``u``: the input, or a recording (its ``u``)."""
    u = np.asarray(getattr(u, "u", u), dtype=float)
    steps = find_steps(u, threshold)
    if not steps:
        return "general"
    held = [s.end - s.index for s in steps if s.end < len(u) - 1]
    return "steps" if len(steps) <= 50 and (not held or np.median(held) >= 50) else "general"
