"""PI gains per region from the regional models, to a specification (the paper's eq. 3): the
design behind `tune`.

Plain Python (numpy, scipy, python-control); no ROS.

**Specification** (default: the paper's section IV): closed-loop rise time (10-90 %) below
4 s, overshoot below 10 %, and the gains of neighbouring regions close to each other, so that
switching between laws disturbs little: here ``max(a, b) / min(a, b) <= max_gain_ratio``
(default 1.5) for the Kp and for the Ki of each pair of neighbouring regions (the paper's
eq. 3 has at most 1.2).

**Start: IMC / lambda tuning** of each region's model K e^(-theta s)/(tau s + 1) for a
closed-loop time constant ``lam`` chosen from the rise-time target (a first-order lag rises
10-90 % in ``ln 9 lam = 2.2 lam``)::

    lam = 0.75 rise_time / ln 9,     Kp = tau / (K (lam + theta)),    Ki = Kp / tau

**Refinement** by numerical optimisation (``scipy.optimize.least_squares`` over the
logarithms of all regions' gains at once) on the discretised closed loop (Tustin PI at Ts with
the exactly discretised model of the structure identify chose, :mod:`closed_loop_checks`).
The residuals:

* per region, the closed loop's unit step response minus the target response
  ``1 - exp(-(t - theta)/lam)`` (model matching: fast, well damped, no slow tail);
* hinge penalties that are zero inside the design margins and grow outside them: overshoot
  above 60 % of the limit, rise time above 85 % of the limit, and a neighbouring-gain ratio
  above ``max_gain_ratio``.

**Checks**, on the gains as written (rounded to 4 digits):

* linear: ``control.step_info`` of ``control.feedback(c2d(PI, 'tustin') * G(z), 1)``;
* realistic, on a plant with actuator saturation under the switching controller
  (``SwitchingPI``), one setpoint step per region inside it, from rest: from 35 % to 65 % of
  the region's identified output range (so both ends are held by an input in the region; the
  rise may still visit other regions when the actuator saturates, as on the real bench);
  metrics by ``pt326_control.step_metrics``. The plant: for a recording of the PT326, the
  nonlinear simulated bench (``PT326Plant``); for any other, the identified regional models
  themselves (:mod:`identified_plant`: nonlinear region switching over the identified
  regions). A :class:`PlantCheck` says which.

The plant can differ from the linear models (saturation; and each bumpless switch of region
during a rise, where the output is not clamped, shifts the integrator by (Kp_old - Kp_new) e).
While a region's bench step is not within 80 % of the limits, that region is re-optimised to
aim faster and the Kp of the regions above it are drawn closer together (up to four times).

**Setpoint feedforward** (when the controller core has it: ``SwitchingPIConfig``'s
``feedforward_temperatures`` / ``feedforward_inputs``): the steady-state map temperature ->
input that holds it, from the identified steps (where each step started, measured, and
where it settles, K times the step later), is written with the gains (``use_feedforward``)
and the bench check runs with it, as the node will. ``--no-feedforward`` leaves it out.

The controller's configuration and its YAML are :mod:`switching_pi_gains`'s. If the
specification cannot be met, the command says which region fails and why (dead time,
actuator saturation, or gains that cannot be close) and writes no gains (exit status 1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from pt326_identification.cli_support import rounded
from pt326_identification.identification.process_models import FirstOrderModel
from pt326_identification.tuning.deployed_config import controller_config, feedforward_map
from pt326_identification.tuning.loop_checks import (
    DESIGN_FORM,
    ClosedLoopStep,
    LoopMetrics,
    bench_step_check,
    interpolated_rise_and_overshoot,
    linear_step_check,
)
from pt326_identification.tuning.model_plant import RegionalModels, model_step_check
from pt326_identification.tuning.models_check import RegionModel, TuningError
from pt326_sim.facts import SAMPLE_TIME
from pt326_sim.plant import PlantParams

LN9 = math.log(9.0)
#: The paper's eq. (3): (Kp, Ki) of regions I, II, III.
PAPER_GAINS = ((1.3, 0.11), (1.5, 0.13), (1.8, 0.12))
LAMBDA_RISE_FRACTION = 0.75  # the start aims at 75 % of the rise-time limit
RISE_MARGIN = 0.85  # the optimiser keeps the rise time below 85 % of the limit ...
OVERSHOOT_MARGIN = 0.6  # ... and the overshoot below 60 % of it
GAIN_DIGITS = 4
ATTEMPTS = 5
BENCH_MARGIN = 0.8  # the tuner retries until the plant check is within 80 % of the limits


@dataclass(frozen=True)
class Specification:
    rise_time: float = 4.0  # s, 10-90 %, closed loop: strictly below
    overshoot: float = 10.0  # %, strictly below
    max_gain_ratio: float = 1.5  # neighbouring regions' Kp (and Ki): max/min at most this
    sample_time: float = SAMPLE_TIME  # s, the controller's (Tustin)

    def __post_init__(self) -> None:
        for name in ("rise_time", "overshoot", "sample_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise TuningError(f"{name.replace('_', ' ')} must be a positive number, "
                                  f"got {v} (--{name.replace('_', '-')})")
        if not (math.isfinite(self.max_gain_ratio) and self.max_gain_ratio >= 1.0):
            raise TuningError(f"the gain ratio must be >= 1, got {self.max_gain_ratio} "
                              "(--max-gain-ratio)")

    def describe(self) -> str:
        return (f"rise < {self.rise_time:g} s, overshoot < {self.overshoot:g} %, neighbouring "
                f"gains within x{self.max_gain_ratio:g}")


@dataclass(frozen=True)
class PlantCheck:
    """Where the gains are checked in closed loop: ``where`` names it in reports, ``run``
    gives the metrics of one setpoint step from rest (config, from, to, duration)."""

    where: str
    run: Callable  # (config, from, to, duration, form) -> LoopMetrics
    unit: str = "degC"

    @staticmethod
    def bench(params: PlantParams, seed: int = 0) -> PlantCheck:
        return PlantCheck("simulated bench", lambda c, a, b, d, form: bench_step_check(
            c, a, b, params, seed, duration_s=d, form=form).metrics)

    @staticmethod
    def identified(regional: RegionalModels, unit: str = "") -> PlantCheck:
        return PlantCheck("identified model", lambda c, a, b, d, form: model_step_check(
            c, a, b, regional, duration_s=d, form=form).metrics, unit)


@dataclass
class RegionResult:
    name: str
    kp: float
    ki: float
    linear: LoopMetrics
    bench: LoopMetrics | None  # the plant check's
    check_step: tuple[float, float] | None


@dataclass
class TuningResult:
    regions: list[RegionResult]
    problems: list[str]
    paper: list[RegionResult] | None = None
    config: object | None = None  # the law's config (a LawConfig): what is written
    ratios: dict = field(default_factory=dict)
    where: str = "simulated bench"
    form: str = DESIGN_FORM  # the controller law the gains were checked with
    details: object | None = None  # a tuner's own account (the twin search's TwinTuning)

    @property
    def met(self) -> bool:
        return not self.problems


def lambda_tuning(model: FirstOrderModel, lam: float) -> tuple[float, float]:
    """IMC / lambda PI: Kp = tau / (K (lam + theta)), Ki = Kp / tau."""
    kp = model.tau / (model.K * (lam + model.theta))
    return kp, kp / model.tau


def _horizon(spec: Specification, models: list[RegionModel]) -> float:
    return 10.0 * spec.rise_time + 5.0 * max(r.model.theta for r in models)


def optimise_gains(models: list[RegionModel], spec: Specification,
                   rise_margins: list[float] | None = None,
                   kp_ratio_limits: list[float] | None = None,
                   closeness: bool = True) -> list[tuple[float, float]]:
    """Least-squares refinement of all regions' gains from the lambda-tuning start.

    ``rise_margins``: per region, the fraction of the rise-time limit the design keeps below;
    ``kp_ratio_limits``: per neighbouring pair, the largest Kp ratio (default: the spec's).
    """
    n = len(models)
    rise_margins = rise_margins or [RISE_MARGIN] * n
    kp_limits = np.log(np.array(kp_ratio_limits or [spec.max_gain_ratio] * (n - 1))) * 0.97
    lam = LAMBDA_RISE_FRACTION * spec.rise_time / LN9
    horizon = _horizon(spec, models)
    steppers = [ClosedLoopStep(r.design_model, spec.sample_time, horizon) for r in models]
    t = steppers[0].t
    targets = [np.where(t > r.model.theta, -np.expm1(-(t - r.model.theta) / lam), 0.0)
               for r in models]
    start = [lambda_tuning(r.model, lam * m / RISE_MARGIN) for r, m in zip(models, rise_margins)]
    x0 = np.log(np.array([g for g, _ in start] + [g for _, g in start]))
    scale = 1.0 / math.sqrt(len(t))
    ratio_limit = math.log(spec.max_gain_ratio) * 0.97

    def residuals(x):
        kp, ki = np.exp(x[:n]), np.exp(x[n:])
        parts = []
        for i in range(n):
            y = steppers[i](kp[i], ki[i])
            if not np.all(np.isfinite(y)) or np.max(np.abs(y)) > 1e3:
                y = np.clip(np.nan_to_num(y, nan=1e3, posinf=1e3, neginf=-1e3), -1e3, 1e3)
            rise, over = interpolated_rise_and_overshoot(t, y)
            rise = min(rise, 10 * spec.rise_time)
            parts.append((y - targets[i]) * scale)
            parts.append([3.0 * max(0.0, over - OVERSHOOT_MARGIN * spec.overshoot) / 100.0,
                          3.0 * max(0.0, rise - rise_margins[i] * spec.rise_time)
                          / spec.rise_time])
        if closeness and n > 1:
            parts.append(3.0 * np.maximum(0.0, np.abs(np.diff(x[:n])) - kp_limits))
            parts.append(3.0 * np.maximum(0.0, np.abs(np.diff(x[n:])) - ratio_limit))
        return np.concatenate([np.atleast_1d(p) for p in parts])

    # gains are written to 4 digits, so 1e-4 in their logarithms is precise enough
    sol = least_squares(residuals, x0, method="trf", diff_step=1e-3, xtol=1e-4, ftol=1e-6,
                        max_nfev=400)
    kp, ki = np.exp(sol.x[:n]), np.exp(sol.x[n:])
    return [(float(a), float(b)) for a, b in zip(kp, ki)]


def neighbour_ratios(gains: list[tuple[float, float]]) -> dict[str, list[float]]:
    def ratios(values):
        return [max(a, b) / min(a, b) for a, b in zip(values, values[1:])]
    return {"kp": ratios([g[0] for g in gains]), "ki": ratios([g[1] for g in gains])}


def evaluate(models: list[RegionModel], gains: list[tuple[float, float]], config,
             spec: Specification, check: PlantCheck | None,
             form: str = DESIGN_FORM) -> list[RegionResult]:
    """Linear and plant checks of one gain set (check: None to skip the plant's), the plant's
    with the controller law ``form``."""
    horizon = _horizon(spec, models)
    out = []
    for r, (kp, ki) in zip(models, gains):
        linear = linear_step_check(r.design_model, kp, ki, spec.sample_time, horizon)
        plant_metrics, step = None, r.check_step()
        if check is not None and step is not None:
            try:
                plant_metrics = check.run(config, step[0], step[1], 10.0 * spec.rise_time,
                                          form)
            except ValueError as exc:
                fix = ("models of another plant: --check-on model" if check.where ==
                       "simulated bench" else "the actuator's range: --output-limits")
                raise TuningError(f"region {r.name}: the {check.where} check step "
                                  f"{step[0]:.4g} -> {step[1]:.4g} {check.unit} cannot be run: "
                                  f"{exc} ({fix}; or --check-on none)") from None
        out.append(RegionResult(r.name, kp, ki, linear, plant_metrics, step))
    return out


def specification_problems(models, results, spec: Specification, ratios,
                           where: str) -> list[str]:
    """Why a gain set misses the specification (empty: it meets it)."""
    problems = []
    for r, res in zip(models, results):
        for place, m in (("linear loop on the model", res.linear), (where, res.bench)):
            if m is None and place == where:
                continue
            if m is None or m.rise_time_s is None:
                problems.append(f"region {res.name}: the {place} never reaches 90 % of the step")
            elif not m.meets(spec.rise_time, spec.overshoot):
                problems.append(_why(r, res, m, place, spec))
    names = [r.name for r in models]
    for which in ("kp", "ki"):
        for i, q in enumerate(ratios[which]):
            if q > spec.max_gain_ratio * (1 + 1e-9):
                problems.append(f"regions {names[i]} and {names[i + 1]}: {which} differ by "
                                f"x{q:.2f}, more than the allowed x{spec.max_gain_ratio:g} "
                                "(--max-gain-ratio)")
    return problems


def _plant_reason(m: LoopMetrics, where: str, rise_failed: bool) -> str:
    if rise_failed and m.saturated_s > 0.3 * (m.rise_time_s or 0):
        return (f"; the actuator was at its limit for {m.saturated_s:.1f} s on the way to 90 % "
                "of the step: the heater cannot deliver the rate asked for (--rise-time)")
    if where == "identified model":
        if rise_failed:
            return ("; what the linear loop leaves out slows it: the actuator limits, and the "
                    "region switches on the way, each shifting the integrator (--rise-time, "
                    "--max-gain-ratio)")
        return ("; what the linear loop leaves out adds it: the controller's setpoint "
                "feedforward, the actuator limits, region switches (--no-feedforward, "
                "--overshoot, --max-gain-ratio)")
    if rise_failed:
        return ("; the bench is slower than the model (nonlinear dynamics, and the integrator "
                "shifts of bumpless switching when the rise visits other regions)")
    return "; the overshoot comes from the bench's nonlinear dynamics and noise"


def _why(region: RegionModel, res: RegionResult, m: LoopMetrics, where: str,
         spec: Specification) -> str:
    got = (f"rise {m.rise_time_s:.2f} s (needs < {spec.rise_time:g}), overshoot "
           f"{m.overshoot_pct:.1f} % (needs < {spec.overshoot:g})")
    model = region.model
    rise_failed = m.rise_time_s is None or m.rise_time_s >= spec.rise_time
    if where != "linear loop on the model":
        a, b = res.check_step
        return (f"region {region.name}: on the {where} (step {a:.4g} -> {b:.4g}) "
                f"{got}{_plant_reason(m, where, rise_failed)}")
    slack = model.theta + spec.sample_time / 2
    reason = ""
    if slack > 0.15 * spec.rise_time:
        reason = (f"; the dead time {model.theta:.2f} s plus half a sample limits how fast a PI "
                  "loop can rise without overshoot (--rise-time)")
    elif spec.rise_time < 5 * spec.sample_time:
        reason = (f"; a rise of {spec.rise_time:g} s is only a few samples of "
                  f"{spec.sample_time:g} s (--sample-time)")
    return f"region {region.name}: on the {where} {got}{reason}"


DEFAULT_CHECK = object()  # tune(): the simulated bench of the default PlantParams


def _controller_base(models, controller: dict | None) -> dict:
    """The other SwitchingPIConfig fields, with the feedforward map from the steps."""
    base = dict(controller or {})
    use_feedforward = base.pop("feedforward", True)
    if "feedforward_temperatures" not in base:
        temps, inputs = feedforward_map(models) if use_feedforward else ((), ())
        base.update(feedforward_temperatures=temps, feedforward_inputs=inputs)
    return base


def _attempts(models, bounds, spec, check, base) -> list[tuple]:
    """Optimise, round, check; while a region's plant check is short of the margin, aim
    faster there. Each attempt: (within the margins, problems, results, config, ratios)."""
    n = len(models)
    margins = [RISE_MARGIN] * n
    kp_limits = [spec.max_gain_ratio] * (n - 1)
    where = check.where if check is not None else ""
    attempts = []
    for _ in range(ATTEMPTS):
        raw = optimise_gains(models, spec, margins, kp_limits)
        gains = [(rounded(kp, GAIN_DIGITS), rounded(ki, GAIN_DIGITS)) for kp, ki in raw]
        config = controller_config(gains, bounds, spec.sample_time, base)
        results = evaluate(models, gains, config, spec, check, base.get("form", DESIGN_FORM))
        ratios = neighbour_ratios(gains)
        problems = specification_problems(models, results, spec, ratios, where)
        short = [i for i, res in enumerate(results) if res.bench is not None and not
                 res.bench.meets(BENCH_MARGIN * spec.rise_time, BENCH_MARGIN * spec.overshoot)]
        attempts.append((not problems and not short, problems, results, config, ratios))
        if attempts[-1][0] or not short:
            break  # done, or failing for a reason the retries cannot change
        for i in short:
            # Short of the margin: aim faster in this region. A rising step saturates the
            # actuator high, so the switching law also visits the regions above, and each
            # bumpless switch (output not clamped) shifts the integrator by
            # (Kp_old - Kp_new) e: bring the Kp of the regions above closer together too.
            margins[i] *= 0.85
            for j in range(i, n - 1):
                kp_limits[j] = min(kp_limits[j], 1.0 + (ratios["kp"][j] - 1.0) * 0.5)
    return attempts


def tune(models: list[RegionModel], bounds, spec: Specification | None = None,
         check: PlantCheck | None = DEFAULT_CHECK, controller: dict | None = None) -> TuningResult:
    """Gains for every region meeting ``spec``, or the problems that prevent it.

    ``check``: where the realistic check runs (:class:`PlantCheck`; None: linear checks
    only). ``controller``: other SwitchingPIConfig fields (output limits, hysteresis, form).
    """
    spec = spec or Specification()
    if check is DEFAULT_CHECK:
        check = PlantCheck.bench(PlantParams())
    base = _controller_base(models, controller)
    attempts = _attempts(models, bounds, spec, check, base)
    # the first attempt within the margins; else the last one meeting the specification;
    # else the one with the fewest problems (the earliest of those)
    chosen = next((a for a in attempts if a[0]), None) or next(
        (a for a in reversed(attempts) if not a[1]), None) or min(
        attempts, key=lambda a: len(a[1]))
    _, problems, results, config, ratios = chosen
    if problems:
        problems = problems + _explain_linear_limits(models, spec, results, ratios)
    paper = None
    if len(models) == len(PAPER_GAINS):
        paper_config = controller_config(PAPER_GAINS, bounds, spec.sample_time, base)
        paper = evaluate(models, list(PAPER_GAINS), paper_config, spec, check,
                         base.get("form", DESIGN_FORM))
    return TuningResult(results, problems, paper, None if problems else config, ratios,
                        check.where if check is not None else "",
                        base.get("form", DESIGN_FORM))


def _explain_linear_limits(models, spec, results, ratios) -> list[str]:
    """When the regions together fail: would each region alone meet the specification?"""
    alone = optimise_gains(models, spec, closeness=False)
    lines = []
    horizon = _horizon(spec, models)
    feasible = []
    for r, (kp, ki) in zip(models, alone):
        m = linear_step_check(r.design_model, kp, ki, spec.sample_time, horizon)
        ok = m.meets(spec.rise_time, spec.overshoot)
        feasible.append(ok)
        if not ok and m.rise_time_s is not None:
            lines.append(f"region {r.name} alone (gains free of the other regions): the best "
                         f"found has rise {m.rise_time_s:.2f} s with overshoot "
                         f"{m.overshoot_pct:.1f} % on {r.design_model.describe()}")
    if all(feasible) and any(q > spec.max_gain_ratio for q in
                             ratios["kp"] + ratios["ki"]):
        q = neighbour_ratios(alone)
        lines.append("each region alone can meet rise and overshoot (Kp "
                     + ", ".join(f"{g[0]:.3g}" for g in alone) + "), but neighbouring gains then "
                     f"differ by up to x{max(q['kp'] + q['ki']):.2f}: relax --max-gain-ratio or "
                     "--rise-time")
    return lines


