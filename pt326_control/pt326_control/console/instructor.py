"""The instructor's group actions, as far as they are decidable without ROS. Plain Python.

* :func:`selected_benches`: the benches a control names: ``"bench": "/ns"`` (one),
  ``"benches": ["/a", "/b"]`` (a group: the tiles selected on the fleet page) or
  ``"benches": "all"``;
* :func:`parse_profile`: a profile as ``setpoint_profile`` takes it (``{"steps":
  [{"time_s": 0, "setpoint_degC": 35}, ...], "end_s": 300}``);
* :func:`bench_limits_of` and :func:`group_problems`: each bench's limits (the controller's
  ``setpoint_limits`` and the driver's trip, from its status) and why a bench cannot run a
  profile (``profile_limits.profile_problems``): a group's profile is sent to none of the
  benches when one of them cannot run it, so a class starts together or not at all;
* :class:`ProfileRun`: the schedule the console follows for one bench (time from the start,
  on the clock it is given: the console node's ROS clock), publishing each step's setpoint
  once, when it is due.
"""

from __future__ import annotations

from dataclasses import dataclass

from pt326_control.console.controls import ControlError, _mapping
from pt326_control.profile_limits import BenchLimits, profile_problems
from pt326_control.setpoint_profile import ProfileError, SetpointProfile

#: a profile the page sends holds at most this many steps
MAX_STEPS = 64
ALL = "all"


def selected_benches(body, benches) -> list[str]:
    """The benches a control is for, sorted; ControlError for none, or an unknown one."""
    body = _mapping(body)
    known = sorted(benches)
    if "bench" in body and "benches" in body:
        raise ControlError("give 'bench' (one) or 'benches' (a list, or \"all\"), not both")
    if "bench" in body:
        chosen = [body["bench"]]
    else:
        chosen = body.get("benches")
        if chosen == ALL:
            if not known:
                raise ControlError("no bench found yet: none yet to steer")
            chosen = known
        if not isinstance(chosen, list) or not chosen:
            raise ControlError("give 'bench': \"/ns\", or 'benches': a list of namespaces or "
                               "\"all\"")
    unknown = [b for b in chosen if not isinstance(b, str) or b not in known]
    if unknown:
        raise ControlError(f"unknown bench {unknown[0]!r}; benches: {known or 'none yet'}")
    return sorted(set(chosen))


def parse_profile(body) -> SetpointProfile:
    """``{"steps": [{"time_s", "setpoint_degC"}, ...], "end_s"}`` -> a profile."""
    body = _mapping(body)
    steps, end = body.get("steps"), body.get("end_s")
    if not isinstance(steps, list) or not steps:
        raise ControlError("give 'steps': a list of {\"time_s\", \"setpoint_degC\"}, and "
                           "'end_s'")
    if len(steps) > MAX_STEPS:
        raise ControlError(f"a profile holds at most {MAX_STEPS} steps")
    try:
        times = tuple(_finite(s["time_s"]) for s in steps)
        values = tuple(_finite(s["setpoint_degC"]) for s in steps)
        return SetpointProfile(times, values, _finite(end))
    except (KeyError, TypeError) as exc:
        raise ControlError(f"each step needs time_s and setpoint_degC, numbers ({exc})"
                           ) from None
    except ProfileError as exc:
        raise ControlError(str(exc)) from None


def _finite(v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"not a number: {v!r}")
    return float(v)


def bench_limits_of(setpoint_limits: tuple[float, float] | None,
                    driver_values: dict) -> BenchLimits | None:
    """A bench's limits from what the console knows of it (None: not all known yet)."""
    try:
        trip = float(driver_values["trip_temperature_degC"])
        margin = float(driver_values["trip_reset_margin_degC"])
    except (KeyError, TypeError, ValueError):
        return None
    if setpoint_limits is None:
        return None
    return BenchLimits(trip, margin, tuple(setpoint_limits))


def group_problems(profile: SetpointProfile, limits: dict[str, BenchLimits | None]
                   ) -> dict[str, list[str]]:
    """Why each bench of a group cannot run ``profile`` (only the benches that cannot)."""
    out = {}
    for bench, lim in sorted(limits.items()):
        problems = (["its limits are not known yet (no controller parameters or driver "
                     "status heard)"] if lim is None else profile_problems(profile, lim))
        if problems:
            out[bench] = problems
    return out


@dataclass
class ProfileRun:
    """One bench's profile as the console runs it: :meth:`due` gives the setpoint to publish
    now (a new step began), else None; :attr:`done` after ``end``."""

    profile: SetpointProfile
    started_at: float
    _step: int = -1

    def due(self, now: float) -> float | None:
        t = now - self.started_at
        step = sum(1 for s in self.profile.times if s <= t) - 1
        if step <= self._step:
            return None
        self._step = step
        return self.profile.values[step]

    def done(self, now: float) -> bool:
        return now - self.started_at >= self.profile.end

    def describe(self, now: float) -> dict:
        return {"step": self._step + 1, "steps": len(self.profile.times),
                "elapsed_s": round(now - self.started_at, 1), "end_s": self.profile.end}
