"""The honest bound: the minimum-time response with at most 1 % overshoot, per setpoint step.

What it is
----------
For one setpoint step r0 -> r1 on a given simulated PT326 (``pt326_sim.plant``, the same plant
parameters the controllers are run on, measurement noise off, the ADC/DAC quantisation on),
starting from the plant's steady state at r0 (at ambient with 0 V for the first step of a
profile), the fastest open-loop input of the form

    bang for T1 seconds  ->  (optionally) the opposite extreme for T2 seconds  ->  hold

where *bang* is full heater (``input_max``, 4.0 DAQ V: the trainer input saturates at 13 V)
for a rise and heater off (0 V) for a fall, the *opposite* pulse is the other extreme (it brakes
the heater state, which runs ahead of the sensor), and *hold* is the input whose steady state is
r1 (``PT326Plant.steady_state_temperature`` inverted by Brent's method, on the DAC's 1 mV grid).
"Fastest" means: the smallest 2 % settling time among the inputs whose response overshoots r1
by at most 1 % of the step. Rise (10-90 %), overshoot and settling are read with the same
``pt326_control.step_metrics.step_metrics`` as the controllers (the step normalised to 0 -> 1 and
smoothed by a centred 1 s moving average), on the same samples: y[k] is the noise-free measured
signal at t_k = k Ts converted by eq. (1), the input switches at the search's times. The
overshoot constraint holds on both readings of the noise-free response: the smoothed one
(``step_metrics``) and the raw samples (the moving average shaves a sharp peak; the bound must not
hide an overshoot behind it).

The switching times are not restricted to the controllers' sample instants: they are searched on
a ``resolution`` grid (0.01 s by default; the plant integrates exactly over any interval), so no
controller sampled at Ts = 0.1 s can settle faster with these inputs; a sampled bang-bang law
would be slower by up to a sample. Any admissible input (within 0..input_max) could in principle
do better than these three-segment ones, but for a plant this close to first order (a heater lag
of 5-16 s, a 0.3 s sensor lag, a 0.1-0.2 s transport delay) bang, brake, hold is the classical
time-optimal structure (one switch per pole, plus the hold).

How it is searched
------------------
1. T1max: the longest bang with no brake whose response overshoots <= 1 % (bisection on T1 to
   ``resolution``; overshoot grows with T1; a bang too short to reach r1 within its window
   does not overshoot: on a slow unit the hold alone is still short of r1 30 s on). The
   one-pulse candidates: T1 in
   [T1max - 1 s, T1max] every 0.05 s, and T1max itself.
2. Brake: for T1 = T1max + dT, dT = 0.05, 0.10, ... s, the shortest opposite pulse T2 that brings
   the overshoot back to <= 1 % (bisection on T2, warm-started from the previous dT), until the
   settling time has not improved for ``patience`` consecutive dT or dT reaches 3 s.
3. Local refinement: T1 +- 1..4 resolution steps around the best candidate, each with its
   shortest admissible brake.
The candidate with the smallest settling time (then the smallest rise time, then the smallest
IAE) wins. Candidates are scored on a window long enough to see them settle (T1 + T2 + 30 s, at
most the step's duration); the winner is re-simulated on the whole step.

Plain Python, no ROS: :func:`minimum_time_bound` for any :class:`~pt326_sim.plant.PlantParams`
(the benchmarks and commissioning's tuning use it); ``bench/minimum_time_bound.py`` prints it.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, fields

import numpy as np
from scipy.optimize import brentq

from pt326_control.setpoint_profile import SetpointProfile
from pt326_control.step_metrics import step_metrics
from pt326_driver.bench.calibration import Calibration
from pt326_sim.plant import PlantParams, PT326Plant, plant_with

TS = 0.1
OVERSHOOT_PCT = 1.0
RESOLUTION = 0.01
#: A setpoint step smaller than this (degC) is not judged against the bound: its 2 % band
#: (0.04 degC at 2 degC) and its 1 % overshoot are then within a few standard deviations of
#: the smoothed measurement noise and the ADC's resolution (about 0.015 degC a count near
#: ambient), so rise, settling and overshoot would read the noise, not the response. Such a
#: step (a profile whose first setpoint is just above a warm room's ambient) is held: its
#: bound is the holding input from the start, and its ``judged`` is False.
SMALLEST_JUDGED_STEP = 2.0
#: The main job's goals per judged step, against this bound: rise (10-90 %) within ``rise`` x
#: and 2 % settling within ``settling`` x the bound's, overshoot at most ``overshoot_pct`` %.
GOALS = {"rise": 1.1, "settling": 1.25, "overshoot_pct": 1.0}


@dataclass(frozen=True)
class BoundStep:
    """The minimum-time input of one step and what its response does."""

    from_degC: float
    to_degC: float
    bang_V: float
    bang_s: float
    brake_V: float
    brake_s: float
    hold_V: float
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float | None  # step_metrics (smoothed), as the controllers are read
    raw_overshoot_pct: float  # the raw noise-free samples
    evaluations: int
    judged: bool = True  # False: smaller than SMALLEST_JUDGED_STEP, no goals for it

    def as_dict(self) -> dict:
        return asdict(self)


def noise_free_plant(overrides: dict, seed: int = 0) -> PT326Plant:
    return plant_with(seed=seed, noise_base=0.0, noise_per_degree=0.0, **overrides)


def holding_input(plant: PT326Plant, temperature: float) -> float:
    """The DAQ input at which the plant settles at ``temperature`` (ValueError if none)."""
    top = plant.params.input_max
    f = lambda v: plant.steady_state_temperature(v) - temperature  # noqa: E731
    if f(0.0) > 0 or f(top) < 0:
        raise ValueError(f"{temperature} degC cannot be held: the plant's steady states span "
                         f"{plant.steady_state_temperature(0.0):.1f}.."
                         f"{plant.steady_state_temperature(top):.1f} degC")
    return brentq(f, 0.0, top)


def settled_at(overrides: dict, temperature: float | None) -> PT326Plant:
    """A noise-free plant at steady state at ``temperature`` (None: at ambient, 0 V)."""
    plant = noise_free_plant(overrides)
    if temperature is not None:
        plant.set_input(holding_input(plant, temperature))
        plant.step(1000.0)  # exact integration: one call; 1000 s >> every time constant
    return plant


class _Step:
    """Simulates candidate inputs for one step from one initial state and scores them."""

    def __init__(self, plant: PT326Plant, r0: float, r1: float, first: bool, duration: float,
                 overshoot_pct: float, raw_limit: bool = True) -> None:
        self.base, self.r1, self.first = plant, r1, first
        self.r0 = r0
        self.up = r1 > r0
        top = plant.params.input_max
        self.bang, self.brake = (top, 0.0) if self.up else (0.0, top)
        self.hold = holding_input(plant, r1)
        self.n_full = int(round(duration / TS))
        self.limit = overshoot_pct
        self.raw_limit = raw_limit
        self.cal = Calibration()
        self.evaluations = 0

    def simulate(self, t1: float, t2: float, n: int) -> np.ndarray:
        """Noise-free measured temperatures at t_k = k Ts, k < n, for bang t1, brake t2, hold."""
        plant = copy.deepcopy(self.base)
        events = [(0.0, self.bang), (t1, self.brake), (t1 + t2, self.hold)]
        events = [(t, u) for i, (t, u) in enumerate(events)
                  if i == len(events) - 1 or events[i + 1][0] > t]  # drop empty segments
        y = np.empty(n)
        now, e = 0.0, 0
        temperature = self.cal.temperature
        for k in range(n):
            y[k] = temperature(plant.measure())
            t_next = (k + 1) * TS
            while e < len(events) and events[e][0] < t_next - 1e-12:
                if events[e][0] > now:
                    plant.step(events[e][0] - now)
                    now = events[e][0]
                plant.set_input(events[e][1])
                e += 1
            plant.step(t_next - now)
            now = t_next
        return y

    def score(self, y: np.ndarray):
        """(metrics of the step as the controllers are read, raw overshoot %)."""
        self.evaluations += 1
        # the step as it sits in a profile: the previous setpoint's last sample, then the step
        r_prev = self.r0 if not self.first else y[0]
        t = np.arange(len(y) + 1) * TS
        yy = np.concatenate([[y[0]], y])
        rr = np.concatenate([[r_prev], np.full(len(y), self.r1)])
        m = step_metrics(t, yy, rr)[-1]
        span = self.r1 - m.from_degC
        raw = max(0.0, float(np.max((y - self.r1) / span)) * 100.0) if span else 0.0
        return m, raw

    def within_limit(self, m, raw) -> bool:
        """It overshoots no more than the limit (a response that has not reached r1 within
        its window does not overshoot)."""
        return ((m.overshoot_pct is None or m.overshoot_pct <= self.limit)
                and (raw <= self.limit or not self.raw_limit))

    def admissible(self, m, raw) -> bool:
        return m.overshoot_pct is not None and self.within_limit(m, raw)

    def evaluate(self, t1: float, t2: float, full: bool = False):
        n = self.n_full if full else min(self.n_full, int((t1 + t2 + 30.0) / TS))
        m, raw = self.score(self.simulate(t1, t2, n))
        return m, raw, self.admissible(m, raw)

    def overshoots(self, t1: float, t2: float) -> bool:
        """Bang t1, brake t2, hold overshoots more than the limit."""
        m, raw, _ = self.evaluate(t1, t2)
        return not self.within_limit(m, raw)


def _key(m) -> tuple:
    return (m.settling_time_s if m.settling_time_s is not None else math.inf,
            m.rise_time_s if m.rise_time_s is not None else math.inf, m.iae_degC_s)


class _Search:
    """The search of one step's bang, brake and hold on a grid of ``resolution`` s (the
    module's *How it is searched*); :attr:`best` the admissible candidate with the smallest
    :func:`_key` so far (its metrics ``m``, bang ``t1``, brake ``t2``)."""

    def __init__(self, step: _Step, resolution: float, duration: float) -> None:
        self.s, self.resolution, self.duration = step, resolution, duration
        self.best: dict = {}

    def consider(self, t1: float, t2: float) -> None:
        m, raw, ok = self.s.evaluate(t1, t2)
        if ok and (not self.best or _key(m) < _key(self.best["m"])):
            self.best.update(m=m, t1=t1, t2=t2)

    def grid(self, x: float) -> float:
        return round(x / self.resolution) * self.resolution

    def last_true(self, pred, lo: int, hi: int) -> int:
        """The largest i in [lo, hi) with pred(i * resolution), given pred(lo) and not
        pred(hi) and pred true then false (bisection on the grid)."""
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if pred(mid * self.resolution):
                lo = mid
            else:
                hi = mid
        return lo

    def longest_bang(self) -> float:
        """1. The longest bang without brake that overshoots no more than the limit (a short
        bang on a slow unit has not reached r1 within its 30 s window: it does not overshoot,
        though it is not a candidate); the bangs up to 1 s shorter are candidates."""
        s, duration = self.s, self.duration
        top = int(round(duration / self.resolution))
        if not s.overshoots(duration, 0.0):
            t1max = duration
        else:
            t1max = self.last_true(lambda t1: not s.overshoots(t1, 0.0), 0, top) * \
                self.resolution
        for t1 in sorted({t1max, *(self.grid(t1max - 0.05 * i) for i in range(1, 21))}):
            if t1 >= 0:
                self.consider(t1, 0.0)
        return t1max

    def shortest_brake(self, t1: float, t2_lo: float) -> float | None:
        """The shortest admissible brake after a bang of t1 (None if none within t1)."""
        s = self.s
        if s.evaluate(t1, t2_lo)[2]:
            return t2_lo
        step, hi = 0.5, t2_lo + 0.5
        while not s.evaluate(t1, hi)[2]:
            t2_lo, hi, step = hi, hi + step, step * 2
            if hi > t1 + 5.0:
                return None
        # the first admissible brake in (t2_lo, hi]: inadmissible, then admissible
        lo_i, hi_i = int(round(t2_lo / self.resolution)), int(round(hi / self.resolution))
        return (self.last_true(lambda t2: not s.evaluate(t1, t2)[2], lo_i, hi_i) + 1) * \
            self.resolution

    def braked(self, t1max: float, patience: int) -> None:
        """2. Longer bangs, each braked just enough, until ``patience`` of them in a row
        improve nothing."""
        t2, stale, d = 0.0, 0, 0
        while stale < patience and d < 60:
            d += 1
            t1 = self.grid(t1max + 0.05 * d)
            t2_new = self.shortest_brake(t1, t2)
            if t2_new is None:
                break
            t2 = t2_new
            before = _key(self.best["m"]) if self.best else None
            self.consider(t1, t2)
            stale = 0 if self.best and _key(self.best["m"]) != before else stale + 1

    def refine(self) -> None:
        """3. The bangs a few grid steps around the best, each with its shortest brake."""
        if not self.best:
            return
        c1, c2 = self.best["t1"], self.best["t2"]
        for i in (-4, -3, -2, -1, 1, 2, 3, 4):
            t1 = self.grid(c1 + i * self.resolution)
            if t1 <= 0:
                continue
            t2 = self.shortest_brake(t1, max(0.0, self.grid(c2 - 4 * self.resolution)))
            if t2 is not None:
                self.consider(t1, t2)


def minimum_time_step(overrides: dict, r0: float | None, r1: float, *, duration: float = 100.0,
                      overshoot_pct: float = OVERSHOOT_PCT, resolution: float = RESOLUTION,
                      brake: bool = True, raw_limit: bool = True,
                      patience: int = 8) -> tuple[BoundStep, np.ndarray]:
    """The minimum-time input for r0 -> r1 (r0 None: from ambient at 0 V, a profile's first
    step) and its response on the whole step (noise-free measured temperature, ``duration`` s
    at Ts)."""
    plant = settled_at(overrides, r0)
    start = plant.params.ambient_temperature if r0 is None else r0
    s = _Step(plant, start, r1, r0 is None, duration, overshoot_pct, raw_limit)
    if abs(r1 - start) < SMALLEST_JUDGED_STEP:
        return _held_step(s, start, r1)
    search = _Search(s, resolution, duration)
    t1max = search.longest_bang()
    if brake and t1max < duration:
        search.braked(t1max, patience)
        search.refine()
    best = search.best
    if not best:
        raise RuntimeError(f"no admissible input found for {start} -> {r1} degC")
    y = s.simulate(best["t1"], best["t2"], s.n_full)
    m, raw = s.score(y)
    step = BoundStep(from_degC=m.from_degC, to_degC=r1, bang_V=s.bang, bang_s=best["t1"],
                     brake_V=s.brake, brake_s=best["t2"], hold_V=s.hold,
                     rise_time_s=m.rise_time_s, settling_time_s=m.settling_time_s,
                     overshoot_pct=m.overshoot_pct, raw_overshoot_pct=raw,
                     evaluations=s.evaluations)
    return step, y


def _held_step(s: _Step, start: float, r1: float) -> tuple[BoundStep, np.ndarray]:
    """A step too small to judge: the holding input from the start, no time metrics."""
    s.bang = s.brake = s.hold
    y = s.simulate(0.0, 0.0, s.n_full)
    return BoundStep(from_degC=float(start), to_degC=r1, bang_V=s.hold, bang_s=0.0,
                     brake_V=s.hold, brake_s=0.0, hold_V=s.hold, rise_time_s=None,
                     settling_time_s=None, overshoot_pct=None, raw_overshoot_pct=0.0,
                     evaluations=1, judged=False), y


def minimum_time_response(overrides: dict, profile: SetpointProfile, **kwargs) -> dict:
    """The bound over a whole profile: each step from the previous setpoint's steady state
    (the first from ambient), concatenated in the profile's time base like a closed-loop run:
    {"t", "y", "u", "r", "switched", "steps": [BoundStep, ...]}."""
    ts, ys, us, rs, steps = [], [], [], [], []
    ends = [*profile.times[1:], profile.end]
    for i, (start, end, r1) in enumerate(zip(profile.times, ends, profile.values)):
        r0 = None if i == 0 else profile.values[i - 1]
        n = int(round((end - start) / TS))
        step, y = minimum_time_step(overrides, r0, r1, duration=n * TS, **kwargs)
        steps.append(step)
        t = np.arange(n) * TS
        u = np.where(t < step.bang_s, step.bang_V,
                     np.where(t < step.bang_s + step.brake_s, step.brake_V, step.hold_V))
        ts.append(start + t)
        ys.append(y)
        us.append(u)  # the input at the start of each sample (it may switch inside one)
        rs.append(np.full(n, r1))
    t = np.concatenate(ts)
    return {"t": t, "y": np.concatenate(ys), "u": np.concatenate(us),
            "r": np.concatenate(rs), "switched": np.zeros(len(t), bool), "steps": steps}


def bound_overrides(params: PlantParams) -> dict:
    """The plant fields of ``params`` as the bound takes them (its noise off)."""
    return {f.name: getattr(params, f.name) for f in fields(params)
            if f.name not in ("noise_base", "noise_per_degree")}


def minimum_time_bound(params: PlantParams, profile: SetpointProfile,
                       **kwargs) -> list[BoundStep]:
    """The bound of every step of ``profile`` on the unit ``params`` (a pure function)."""
    return minimum_time_response(bound_overrides(params), profile, **kwargs)["steps"]
