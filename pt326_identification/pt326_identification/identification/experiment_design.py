"""The identification experiment designed for what must be fitted. Plain Python; no ROS.

What the heater model (:mod:`heater_model`) needs: a step that ends at every knot (each knot's
rise and time constant), the three regions of eq. (2), rising and falling (the time
constant follows the level: a fall shows it from the other side), and 0 V at the end (the
fall to ambient, the predictive law's ``model_time_constants[0]``). The whole-record fit
carries the state through every step, so no step needs to settle: a hold of about one time
constant fixes both the rise and the time constant when the noise is small.

The sequence (DAQ volts): 0 (rest) -> 1 -> 2 -> 3 -> top -> 1 -> 0, where *top* is the
heater's limit (``input_max``, 4.0 V on the PT326) when the bench can take it: the fall
top -> 1 V crosses all three regions downwards and shows tau(1 V) from above (the rise
0 -> 1 V shows it from below). A bench the limit stops before the top (a strong heater in
a warm room) gets the top as a pulse from 1 V instead, before the last 0 V:
0 -> 1 -> 2 -> 3 -> 1 -> top -> 0 (a law's every bang runs at the top: its rise must be
measured, not extrapolated from 3 V); one whose rising hold of the top the limit cut short
(a pulse from 3 V) gets that second pulse as well: 0 -> 1 -> 2 -> 3 -> top -> 1 -> top -> 0.
Each hold lasts ``hold`` time constants of the prior model at its level; the final 0 V hold
:data:`END_TIME_CONSTANTS` of them.

**Never past the trip limit.** The schedule is simulated with a *conservative* copy of the
prior (its rise x :data:`RISE_SAFETY`, its time constants x :data:`TIME_CONSTANT_SAFETY`:
hotter, sooner, than any unit of the family); a rising hold that would take that prediction
above ``highest_temperature`` is cut short to where it reaches it (a pulse: the fit does not
need it to settle), and a level whose hold would be shorter than :data:`MIN_HOLD_S` is left
out, with the levels above it.

**As short as the fit allows.** ``hold`` is the smallest of :data:`HOLD_CHOICES` whose
predicted standard errors (the Fisher information of the prior model on the schedule, with
the noise ``noise_std``: ``cov = noise^2 (J^T J)^-1``) are within :data:`SE_TARGETS` of
every rise and time constant, and not below :data:`MIN_HOLD_TIME_CONSTANTS` (the noise is not
the only error: a real heater is not exactly this model, and a longer hold averages that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pt326_control.setpoint_profile import SetpointProfile
from pt326_identification.identification.heater_model import HeaterModel
from pt326_identification.identification.output_error_fit import jacobian
from pt326_sim.facts import REGION_BOUNDS, SAMPLE_TIME

RISING = (1.0, 2.0, 3.0)  # below the top, one level per region (eq. 2's steps end there)
FALLING = (1.0, 0.0)
END_TIME_CONSTANTS = 2.0
RISE_SAFETY = 1.3  # the family's x1.2 rise at the throttle that gives most (x1.15): 1.39
TIME_CONSTANT_SAFETY = 0.7
MIN_HOLD_S = 2.0
HOLD_CHOICES = (0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0)
MIN_HOLD_TIME_CONSTANTS = 1.0
#: predicted relative standard errors to reach: a fifth of issue 20's accuracy goals
SE_TARGETS = {"rise": 0.004, "tau": 0.02}
NOISE_STD = 0.05  # degC: the PT326's measured noise at 60 degC (simulated bench: 0.02-0.07)
REST_S = 1.0  # 0 V at the start: the fit's ambient
TAIL_S = 3.0  # s after a cut hold in which the sensor still rises (lags, delay)
#: a top level held once, shorter than this many of its time constants, is a pulse: the fit
#: ties its time constant to the knot below (the pulse fixes the rise; two pulses from levels
#: far apart fix both)
PULSE_TIME_CONSTANTS = 0.75


@dataclass(frozen=True)
class ExperimentDesign:
    levels: tuple[float, ...]  # V, held in turn from t = 0
    durations: tuple[float, ...]  # s
    hold_time_constants: float
    predicted_peak: float  # degC, by the conservative model
    predicted_std_errors: dict[str, float]  # relative, by the prior model
    highest_temperature: float
    cut_short: tuple[float, ...] = ()  # levels whose hold the limit shortened
    tied_top: bool = False  # the top only a pulse: the fit ties its time constant

    @property
    def duration(self) -> float:
        return float(sum(self.durations))

    @property
    def schedule(self) -> SetpointProfile:
        return SetpointProfile.from_steps(self.levels, self.durations)

    def describe(self) -> str:
        steps = ", ".join(f"{v:g} V {d:.1f} s" for v, d in zip(self.levels, self.durations))
        return (f"{steps}: {self.duration:.0f} s, holds of {self.hold_time_constants:g} time "
                f"constants; predicted peak {self.predicted_peak:.1f} degC (limit "
                f"{self.highest_temperature:g}, conservative model)")

    def as_dict(self) -> dict:
        return {"levels_V": list(self.levels), "durations_s": list(self.durations),
                "duration_s": self.duration, "hold_time_constants": self.hold_time_constants,
                "predicted_peak_degC": self.predicted_peak,
                "highest_temperature_degC": self.highest_temperature,
                "cut_short_V": list(self.cut_short),
                "predicted_relative_std_errors": dict(self.predicted_std_errors)}


def _samples(levels, durations, ts) -> np.ndarray:
    return np.concatenate([np.full(int(round(d / ts)), v) for v, d in zip(levels, durations)])


def _peak(model: HeaterModel, levels, durations, ts) -> float:
    return float(np.max(model.simulate(_samples(levels, durations, ts), ts)))


def _longest_hold(model, levels, durations, level, wanted, limit, ts) -> float:
    """The longest hold of ``level`` (at most ``wanted``) after ``levels`` that keeps the
    conservative prediction at or below ``limit`` (bisection to a sample)."""
    def peak(d):  # with what the lags still bring after the hold (a short 0 V tail)
        return _peak(model, (*levels, level, 0.0), (*durations, d, TAIL_S), ts)
    if peak(wanted) <= limit:
        return wanted
    lo, hi = 0.0, wanted
    while hi - lo > ts:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if peak(mid) <= limit else (lo, mid)
    return math.floor(lo / ts) * ts


def _sequence(prior, conservative, rising, falling, hold, limit, ts, prefix):
    levels, durations, cut = [*prefix[0]], [*prefix[1]], []
    for level in rising:
        if level <= levels[-1]:
            continue
        wanted = round(hold * float(prior.time_constant(level)) / ts) * ts
        d = _longest_hold(conservative, levels, durations, level, wanted, limit, ts)
        if d < MIN_HOLD_S:
            break
        if d < wanted:
            cut.append(level)
        levels.append(level)
        durations.append(d)
    top = rising[-1] if rising else None
    for level in falling:
        if level < levels[-1]:
            if level == 0.0 and top is not None and (top not in levels or top in cut):
                _top_pulse(conservative, levels, durations, cut, top, hold * float(
                    prior.time_constant(top)), limit, ts)
            k = END_TIME_CONSTANTS if level == 0.0 else hold
            levels.append(level)
            durations.append(round(k * float(prior.time_constant(level)) / ts) * ts)
    return tuple(levels), tuple(float(d) for d in durations), tuple(cut)


def _top_pulse(conservative, levels, durations, cut, top, wanted, limit, ts) -> None:
    """The top level the rising steps could not hold (the limit came first), as a pulse
    from the lower level the fall left the bench at: every bang of a law runs at the top,
    from a temperature well below its end, so its rise and time constant are measured
    there, not extrapolated from 3 V. A top whose rising hold the limit cut short (a pulse
    from 3 V) gets this one too: two pulses from levels far apart separate the top's rise
    from its time constant, which one short pulse cannot (appended in place when it lasts
    at least :data:`MIN_HOLD_S`)."""
    d = _longest_hold(conservative, levels, durations, top, round(wanted / ts) * ts, limit,
                      ts)
    if d >= MIN_HOLD_S:
        levels.append(top)
        durations.append(d)
        if top not in cut:
            cut.append(top)


def predicted_std_errors(prior: HeaterModel, levels, durations, ts: float,
                         noise_std: float = NOISE_STD) -> dict[str, float]:
    """Relative standard errors of every parameter the fit of the schedule would give if the
    bench were ``prior`` with white noise ``noise_std`` (degC)."""
    u = _samples(levels, durations, ts)
    knots = tuple(sorted(set(levels)))
    model = HeaterModel(prior.ambient, knots, tuple(prior.steady_rise(k) for k in knots),
                        tuple(prior.time_constant(k) for k in knots), prior.sensor_lag,
                        prior.transport_delay, prior.input_max)
    p = model.vector()
    j = jacobian(lambda x: model.with_vector(x).simulate(u, ts), p, np.zeros(len(p)))
    try:
        cov = noise_std ** 2 * np.linalg.inv(j.T @ j)
    except np.linalg.LinAlgError:
        return {n: math.inf for n in model.parameter_names}
    se = np.sqrt(np.abs(np.diag(cov)))
    return {n: float(s / abs(v)) if v else math.inf
            for n, s, v in zip(model.parameter_names, se, p)}


def _meets_targets(se: dict[str, float], cut=()) -> bool:
    """Every rise and time constant within its target (a level the limit cut short is a
    pulse: its own knot cannot be held long enough, whatever the other holds)."""
    skip = {f"rise@{v:g}V" for v in cut} | {f"tau@{v:g}V" for v in cut}
    return all(v <= SE_TARGETS["rise" if n.startswith("rise") else "tau"]
               for n, v in se.items() if n.startswith(("rise", "tau")) and n not in skip)


def design_experiment(prior: HeaterModel, highest_temperature: float = 70.0,
                      sample_time: float = SAMPLE_TIME, noise_std: float = NOISE_STD,
                      hold: float | None = None, rising: tuple[float, ...] | None = None,
                      falling: tuple[float, ...] = FALLING,
                      prefix: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0,), (REST_S,)),
                      safety: tuple[float, float] = (RISE_SAFETY, TIME_CONSTANT_SAFETY),
                      require_regions: bool = True) -> ExperimentDesign:
    """The shortest schedule through all three regions, rising and falling, that the fit
    needs and the limit allows (see the module). ``prior``: what is known of the bench (the
    paper's bench at the ambient measured; or a first fit); ``hold``: force the hold (time
    constants) instead of choosing it; ``rising``/``falling``: the levels (default 1, 2, 3,
    the heater's limit / 1, 0); ``prefix``: levels and durations already run (a design in
    stages: the continuation is predicted from where they leave the bench); ``safety``: the
    conservative copy's (rise, time constant) factors."""
    ts = float(sample_time)
    if not prior.ambient < highest_temperature:
        raise ValueError(f"the bench is at {prior.ambient:.1f} degC, not below the highest "
                         f"temperature {highest_temperature:g} degC: nothing can be heated")
    rising = (*RISING, prior.input_max) if rising is None else tuple(rising)
    conservative = prior.scaled(*safety)
    choices = (hold,) if hold is not None else tuple(
        h for h in HOLD_CHOICES if h >= MIN_HOLD_TIME_CONSTANTS)
    for h in choices:
        levels, durations, cut = _sequence(prior, conservative, rising, falling, h,
                                           highest_temperature, ts, prefix)
        se = predicted_std_errors(prior, levels, durations, ts, noise_std)
        if _meets_targets(se, cut) or h == choices[-1]:
            break
    mids = [(a + b) / 2 for a, b in zip(levels, levels[1:])]  # a step's region: its middle
    regions = {0 if m < REGION_BOUNDS[0] else 1 if m < REGION_BOUNDS[1] else 2 for m in mids}
    if require_regions and regions != {0, 1, 2}:
        raise ValueError(f"the bench cannot be taken through all three regions below "
                         f"{highest_temperature:g} degC (the conservative model reaches it "
                         f"at {max(levels):g} V): lower the room's temperature or raise the "
                         "trip limit")
    top = max(levels)
    holds = [d for v, d in zip(levels, durations) if v == top]
    tied = len(holds) == 1 and holds[0] < PULSE_TIME_CONSTANTS * float(prior.time_constant(top))
    return ExperimentDesign(levels, durations, h,
                            _peak(conservative, levels, durations, ts), se,
                            float(highest_temperature), cut, tied)
