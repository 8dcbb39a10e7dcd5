"""`tune`: PI gains per region from the regional models, to a specification (the paper's eq. 3).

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
the exactly discretised model, :mod:`closed_loop_checks`). The residuals:

* per region, the closed loop's unit step response minus the target response
  ``1 - exp(-(t - theta)/lam)`` (model matching: fast, well damped, no slow tail);
* hinge penalties that are zero inside the design margins and grow outside them: overshoot
  above 60 % of the limit, rise time above 85 % of the limit, and a neighbouring-gain ratio
  above ``max_gain_ratio``.

**Checks**, on the gains as written (rounded to 4 digits):

* linear: ``control.step_info`` of ``control.feedback(c2d(PI, 'tustin') * G(z), 1)``;
* realistic: the nonlinear simulated bench with actuator saturation under the switching
  controller (``PT326Plant`` + ``SwitchingPI``), one setpoint step per region inside it, from
  rest: from 35 % to 65 % of the region's identified output range (so both ends are held by
  an input in the region; the rise may still visit other regions when the actuator
  saturates, as on the real bench); metrics by ``pt326_control.step_metrics``.

The bench can differ from the linear models (saturation; and each bumpless switch of region
during a rise, where the output is not clamped, shifts the integrator by (Kp_old - Kp_new) e).
While a region's bench step is not within 80 % of the limits, that region is re-optimised to
aim faster and the Kp of the regions above it are drawn closer together (up to four times).

**Setpoint feedforward** (when the controller core has it: ``SwitchingPIConfig``'s
``feedforward_temperatures`` / ``feedforward_inputs``): the steady-state map temperature ->
input that holds it, from the identified steps (where each step started, measured, and
where it settles, K times the step later), is written with the gains (``use_feedforward``)
and the bench check runs with it, as the node will. ``--no-feedforward`` leaves it out.

If the specification cannot be met, the command says which region fails and why (dead time,
actuator saturation, or gains that cannot be close) and writes no gains (exit status 1).
The YAML (``-o``) is the ``switching_pi`` node's ``--params-file``.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from pt326_control.control_loop import loop_parameters
from pt326_control.controllers import DEFAULT_FORM, ConfigError, all_parameters, forms
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_sim.facts import EQ3_KI, EQ3_KP
from pt326_sim.plant import PlantParams

from .cli_support import (
    EXIT_NOT_MET,
    InputError,
    add_bench_arguments,
    check_bench_arguments,
    read_yaml,
    rounded,
    run_command,
    write_yaml,
)
from .closed_loop_checks import (
    ClosedLoopStep,
    LoopMetrics,
    bench_step_check,
    interpolated_rise_and_overshoot,
    linear_step_check,
)
from .process_models import FirstOrderModel

LN9 = math.log(9.0)
#: The paper's eq. (3): (Kp, Ki) of regions I, II, III.
PAPER_GAINS = tuple(zip(EQ3_KP, EQ3_KI))
LAMBDA_RISE_FRACTION = 0.75  # the start aims at 75 % of the rise-time limit
RISE_MARGIN = 0.85  # the optimiser keeps the rise time below 85 % of the limit ...
OVERSHOOT_MARGIN = 0.6  # ... and the overshoot below 60 % of it
GAIN_DIGITS = 4
CHECK_STEP = (0.35, 0.65)  # the bench check steps across this part of each output range
ATTEMPTS = 5
BENCH_MARGIN = 0.8  # the tuner retries until the bench is within 80 % of the limits


class TuningError(InputError):
    """Models or a specification that cannot be used; the message says why."""


@dataclass(frozen=True)
class Specification:
    rise_time: float = 4.0  # s, 10-90 %, closed loop: strictly below
    overshoot: float = 10.0  # %, strictly below
    max_gain_ratio: float = 1.5  # neighbouring regions' Kp (and Ki): max/min at most this
    sample_time: float = 0.1  # s, the controller's (Tustin)

    def __post_init__(self) -> None:
        for name in ("rise_time", "overshoot", "sample_time"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise TuningError(f"{name.replace('_', ' ')} must be a positive number, "
                                  f"got {v}")
        if not (math.isfinite(self.max_gain_ratio) and self.max_gain_ratio >= 1.0):
            raise TuningError(f"the gain ratio must be >= 1, got {self.max_gain_ratio}")

    def describe(self) -> str:
        return (f"rise < {self.rise_time:g} s, overshoot < {self.overshoot:g} %, neighbouring "
                f"gains within x{self.max_gain_ratio:g}")


@dataclass(frozen=True)
class RegionModel:
    name: str
    model: FirstOrderModel
    output_range: tuple[float, float] | None  # degC the region was identified over
    #: (input V, steady output degC) at the ends of the region's steps: where each step
    #: started (measured) and where it settles (that plus K times the step)
    steady_points: tuple[tuple[float, float], ...] = ()

    def check_step(self) -> tuple[float, float] | None:
        if self.output_range is None:
            return None
        lo, hi = self.output_range
        return lo + CHECK_STEP[0] * (hi - lo), lo + CHECK_STEP[1] * (hi - lo)


@dataclass
class RegionResult:
    name: str
    kp: float
    ki: float
    linear: LoopMetrics
    bench: LoopMetrics | None
    check_step: tuple[float, float] | None


@dataclass
class TuningResult:
    regions: list[RegionResult]
    problems: list[str]
    paper: list[RegionResult] | None = None
    config: SwitchingPIConfig | None = None
    ratios: dict = field(default_factory=dict)
    form: str = DEFAULT_FORM  # the controller law the gains were checked with

    @property
    def met(self) -> bool:
        return not self.problems


# ---- models ------------------------------------------------------------------------------
def load_models(path: str | Path) -> tuple[list[RegionModel], tuple[float, ...]]:
    """The regions (K, tau, theta, output range) and region bounds of an `identify` YAML."""
    data = read_yaml(path)
    regions = data.get("regions")
    if not isinstance(regions, list) or not regions:
        raise TuningError(f"{path}: no 'regions' list (write it with identify -o)")
    out = []
    for i, entry in enumerate(regions):
        name = str(entry.get("region", i + 1)) if isinstance(entry, dict) else str(i + 1)
        try:
            k, tau = float(entry["K"]), float(entry["tau"])
            theta = float(entry.get("theta", 0.0) or 0.0)
        except (KeyError, TypeError, ValueError):
            raise TuningError(f"{path}: region {name} needs numbers K, tau (and theta)") \
                from None
        if not all(math.isfinite(v) for v in (k, tau, theta)):
            raise TuningError(f"{path}: region {name}: K, tau, theta must be finite")
        if k <= 0:
            raise TuningError(f"{path}: region {name}: K = {k:g}; a PI for the heater needs "
                              "a positive process gain")
        if tau <= 0 or theta < 0:
            raise TuningError(f"{path}: region {name}: need tau > 0 and theta >= 0")
        rng = entry.get("output_range")
        output_range = None
        if isinstance(rng, list) and len(rng) == 2 and all(
                isinstance(v, (int, float)) and math.isfinite(v) for v in rng) and rng[1] > rng[0]:
            output_range = (float(rng[0]), float(rng[1]))
        points = []
        for step in entry.get("steps") or []:
            try:
                u0, u1, y0 = float(step["from"]), float(step["to"]), float(step["initial_output"])
            except (KeyError, TypeError, ValueError):
                continue
            points += [(u0, y0), (u1, y0 + k * (u1 - u0))]
        out.append(RegionModel(name, FirstOrderModel(k, tau, theta), output_range,
                               tuple(points)))
    bounds = data.get("region_bounds", [])
    try:
        bounds = tuple(float(b) for b in (bounds or []))
    except (TypeError, ValueError):
        raise TuningError(f"{path}: region_bounds must be numbers") from None
    if len(bounds) != len(out) - 1:
        raise TuningError(f"{path}: {len(out)} regions need {len(out) - 1} region bounds, "
                          f"got {list(bounds)} (a region without a model cannot be tuned; "
                          "identify every region)")
    return out, bounds


def feedforward_map(models: list[RegionModel]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The steady-state map temperature -> input that holds it, from the identified steps
    (each input level once: the mean of the temperatures found for it), for the controller's
    setpoint feedforward. Empty if the steps do not give a map rising with the input."""
    levels: dict[float, list[float]] = {}
    for r in models:
        for u, y in r.steady_points:
            levels.setdefault(round(u, 6), []).append(y)
    if len(levels) < 2:
        return (), ()
    inputs = sorted(levels)
    temps = [float(np.mean(levels[u])) for u in inputs]
    if any(b <= a for a, b in zip(temps, temps[1:])):
        return (), ()
    return tuple(rounded(t) for t in temps), tuple(float(u) for u in inputs)


#: Whether the controller core has the setpoint feedforward (the steady-state map).


# ---- design ------------------------------------------------------------------------------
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
    steppers = [ClosedLoopStep(r.model, spec.sample_time, horizon) for r in models]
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


def evaluate(models: list[RegionModel], gains: list[tuple[float, float]],
             config: SwitchingPIConfig, spec: Specification,
             bench: PlantParams | None, seed: int = 0,
             form: str = DEFAULT_FORM) -> list[RegionResult]:
    """Linear and bench checks of one gain set (bench: None to skip it)."""
    horizon = _horizon(spec, models)
    out = []
    for r, (kp, ki) in zip(models, gains):
        linear = linear_step_check(r.model, kp, ki, spec.sample_time, horizon)
        bench_metrics, step = None, r.check_step()
        if bench is not None and step is not None:
            try:
                bench_metrics = bench_step_check(config, step[0], step[1], bench, seed,
                                                 duration_s=10.0 * spec.rise_time,
                                                 form=form).metrics
            except ValueError as exc:
                raise TuningError(f"region {r.name}: the bench check step {step[0]:.1f} -> "
                                  f"{step[1]:.1f} degC cannot be run: {exc} (models of another "
                                  "bench: --no-bench-check)") from None
        out.append(RegionResult(r.name, kp, ki, linear, bench_metrics, step))
    return out


def _problems(models, results, spec: Specification, ratios) -> list[str]:
    problems = []
    for r, res in zip(models, results):
        for where, m in (("linear loop on the model", res.linear), ("simulated bench", res.bench)):
            if m is None and where == "simulated bench":
                continue
            if m is None or m.rise_time_s is None:
                problems.append(f"region {res.name}: the {where} never reaches 90 % of the step")
            elif not m.meets(spec.rise_time, spec.overshoot):
                problems.append(_why(r, res, m, where, spec))
    names = [r.name for r in models]
    for which in ("kp", "ki"):
        for i, q in enumerate(ratios[which]):
            if q > spec.max_gain_ratio * (1 + 1e-9):
                problems.append(f"regions {names[i]} and {names[i + 1]}: {which} differ by "
                                f"x{q:.2f}, more than the allowed x{spec.max_gain_ratio:g}")
    return problems


def _why(region: RegionModel, res: RegionResult, m: LoopMetrics, where: str,
         spec: Specification) -> str:
    got = (f"rise {m.rise_time_s:.2f} s (needs < {spec.rise_time:g}), overshoot "
           f"{m.overshoot_pct:.1f} % (needs < {spec.overshoot:g})")
    model = region.model
    rise_failed = m.rise_time_s is None or m.rise_time_s >= spec.rise_time
    if where == "simulated bench":
        a, b = res.check_step
        reason = ""
        if rise_failed and m.saturated_s > 0.3 * (m.rise_time_s or 0):
            reason = (f"; the actuator was at its limit for {m.saturated_s:.1f} s on the way to "
                      "90 % of the step: the heater cannot deliver the rate asked for")
        elif rise_failed:
            reason = ("; the bench is slower than the model (nonlinear dynamics, and the "
                      "integrator shifts of bumpless switching when the rise visits other "
                      "regions)")
        else:
            reason = "; the overshoot comes from the bench's nonlinear dynamics and noise"
        return f"region {region.name}: on the {where} (step {a:.1f} -> {b:.1f} degC) {got}{reason}"
    slack = model.theta + spec.sample_time / 2
    reason = ""
    if slack > 0.15 * spec.rise_time:
        reason = (f"; the dead time {model.theta:.2f} s plus half a sample limits how fast a PI "
                  "loop can rise without overshoot")
    elif spec.rise_time < 5 * spec.sample_time:
        reason = f"; a rise of {spec.rise_time:g} s is only a few samples of {spec.sample_time:g} s"
    return f"region {region.name}: on the {where} {got}{reason}"


def tune(models: list[RegionModel], bounds, spec: Specification | None = None,
         bench: PlantParams | None = PlantParams(), seed: int = 0,
         controller: dict | None = None) -> TuningResult:
    """Gains for every region meeting ``spec``, or the problems that prevent it.

    ``bench``: the simulated bench for the realistic check (None: linear checks only).
    ``controller``: other SwitchingPIConfig fields (output limits, hysteresis) and ``form``
    (the registry's controller law).
    """
    spec = spec or Specification()
    base = dict(controller or {})
    form = base.pop("form", DEFAULT_FORM)
    use_feedforward = base.pop("feedforward", True)
    if "feedforward_temperatures" not in base:
        temps, inputs = feedforward_map(models) if use_feedforward else ((), ())
        base.update(feedforward_temperatures=temps, feedforward_inputs=inputs)

    def config_for(gains) -> SwitchingPIConfig:
        try:
            return SwitchingPIConfig(kp=tuple(g[0] for g in gains), ki=tuple(g[1] for g in gains),
                                     region_bounds=tuple(bounds),
                                     sample_time=spec.sample_time, **base)
        except ConfigError as exc:
            raise TuningError(f"controller configuration: {exc}") from None

    n = len(models)
    margins = [RISE_MARGIN] * n
    kp_limits = [spec.max_gain_ratio] * (n - 1)
    attempts = []  # (within the bench margin, problems, results, config, ratios)
    for _ in range(ATTEMPTS):
        raw = optimise_gains(models, spec, margins, kp_limits)
        gains = [(rounded(kp, GAIN_DIGITS), rounded(ki, GAIN_DIGITS)) for kp, ki in raw]
        config = config_for(gains)
        results = evaluate(models, gains, config, spec, bench, seed, form)
        ratios = neighbour_ratios(gains)
        problems = _problems(models, results, spec, ratios)
        bench_short = [i for i, res in enumerate(results) if res.bench is not None and not
                       res.bench.meets(BENCH_MARGIN * spec.rise_time,
                                       BENCH_MARGIN * spec.overshoot)]
        attempts.append((not problems and not bench_short, problems, results, config, ratios))
        if attempts[-1][0] or not bench_short:
            break  # done, or failing for a reason the bench retries cannot change
        for i in bench_short:
            # The bench is short of the margin: aim faster in this region. A rising step
            # saturates the actuator high, so the switching law also visits the regions
            # above, and each bumpless switch (output not clamped) shifts the integrator by
            # (Kp_old - Kp_new) e: bring the Kp of the regions above closer together too.
            margins[i] *= 0.85
            for j in range(i, n - 1):
                kp_limits[j] = min(kp_limits[j], 1.0 + (ratios["kp"][j] - 1.0) * 0.5)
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
        paper_config = config_for(PAPER_GAINS)
        paper = evaluate(models, list(PAPER_GAINS), paper_config, spec, bench, seed, form)
    return TuningResult(results, problems, paper, None if problems else config, ratios, form)


def _explain_linear_limits(models, spec, results, ratios) -> list[str]:
    """When the regions together fail: would each region alone meet the specification?"""
    alone = optimise_gains(models, spec, closeness=False)
    lines = []
    horizon = _horizon(spec, models)
    feasible = []
    for r, (kp, ki) in zip(models, alone):
        m = linear_step_check(r.model, kp, ki, spec.sample_time, horizon)
        ok = m.meets(spec.rise_time, spec.overshoot)
        feasible.append(ok)
        if not ok and m.rise_time_s is not None:
            lines.append(f"region {r.name} alone (gains free of the other regions): the best "
                         f"found has rise {m.rise_time_s:.2f} s with overshoot "
                         f"{m.overshoot_pct:.1f} % on {r.model.describe()}")
    if all(feasible) and any(q > spec.max_gain_ratio for q in
                             ratios["kp"] + ratios["ki"]):
        q = neighbour_ratios(alone)
        lines.append("each region alone can meet rise and overshoot (Kp "
                     + ", ".join(f"{g[0]:.3g}" for g in alone) + "), but neighbouring gains then "
                     f"differ by up to x{max(q['kp'] + q['ki']):.2f}: relax --max-gain-ratio or "
                     "the rise time")
    return lines


# ---- report ------------------------------------------------------------------------------
def _fmt(v, spec=".2f") -> str:
    return "-" if v is None else format(v, spec)


def format_report(models: list[RegionModel], result: TuningResult, spec: Specification) -> str:
    """Per region the gains and what they achieve, new and eq. (3), on the model and the bench."""
    head = f"  {'region':<6}  {'gains':<7} {'Kp':>8} {'Ki':>8} |"
    lines = [f"specification: {spec.describe()}; Ts {spec.sample_time:g} s (Tustin)", "",
             head + f" {'linear loop on the model':<24} | simulated bench, one step in the region",
             " " * len(head) + f" {'rise s':>6} {'settle s':>8} {'os %':>6}"
             f" | {'step degC':<13} {'rise s':>6} {'settle s':>8} {'os %':>6}",
             "  " + "-" * 96]

    def row(name, label, res: RegionResult):
        b = res.bench
        step = ("-" if res.check_step is None
                else f"{res.check_step[0]:.1f}->{res.check_step[1]:.1f}")
        lin = res.linear
        return (f"  {name:<6}  {label:<7} {res.kp:8.4f} {res.ki:8.4f} | "
                f"{_fmt(lin.rise_time_s):>6} {_fmt(lin.settling_time_s):>8} "
                f"{_fmt(lin.overshoot_pct, '.1f'):>6} | {step:<13} "
                f"{_fmt(b.rise_time_s if b else None):>6} "
                f"{_fmt(b.settling_time_s if b else None):>8} "
                f"{_fmt(b.overshoot_pct if b else None, '.1f'):>6}")

    for i, (r, res) in enumerate(zip(models, result.regions)):
        lines.append(row(r.name, "new", res))
        if result.paper:
            lines.append(row("", "eq. (3)", result.paper[i]))
    if len(models) > 1:
        q = result.ratios
        lines += ["", "  neighbouring-gain ratios (new): Kp "
                  + ", ".join(f"x{v:.2f}" for v in q["kp"]) + "; Ki "
                  + ", ".join(f"x{v:.2f}" for v in q["ki"])]
    return "\n".join(lines)


def switching_pi_parameters(config: SwitchingPIConfig, form: str = DEFAULT_FORM) -> dict:
    """The ``switching_pi`` section of a params file (``/**/switching_pi``: any namespace)
    for these gains, checked against the node's own parameter schema. The loop deployed is
    the loop checked: the derivative too (tune's gains were checked with this value)."""
    try:
        return (loop_parameters() + all_parameters()).section(
            "switching_pi", {"form": form, **config.to_parameters()})
    except ValueError as exc:  # e.g. one region: no bounds, which ROS cannot hold empty
        raise TuningError(f"the gains cannot be written for the switching_pi node: {exc}") \
            from None


# ---- command -----------------------------------------------------------------------------
def _parse(argv):
    p = argparse.ArgumentParser(
        prog="tune",
        description="PI gains per region from the models `identify` wrote, to a "
                    "specification (default: the paper's rise < 4 s, overshoot < 10 %%, "
                    "neighbouring gains close); checked on the discretised linear loop "
                    "(python-control) and on the nonlinear simulated bench with actuator "
                    "saturation. Writes the switching_pi node's --params-file.")
    p.add_argument("models", help="models YAML written by identify -o")
    d = Specification()
    p.add_argument("--rise-time", type=float, default=d.rise_time,
                   help="closed-loop 10-90 %% rise time limit, s (default: %(default)s)")
    p.add_argument("--overshoot", type=float, default=d.overshoot,
                   help="overshoot limit, %% (default: %(default)s)")
    p.add_argument("--max-gain-ratio", type=float, default=d.max_gain_ratio,
                   help="neighbouring regions' Kp and Ki within this factor (default: "
                        "%(default)s)")
    p.add_argument("--sample-time", type=float, default=d.sample_time,
                   help="controller sample time, s (default: %(default)s)")
    c = SwitchingPIConfig()
    p.add_argument("--output-limits", type=float, nargs=2, default=[c.output_min, c.output_max],
                   metavar=("MIN", "MAX"), help="actuator limits, V (default: %(default)s)")
    p.add_argument("--hysteresis", type=float, default=c.hysteresis,
                   help="region switching hysteresis, V (default: %(default)s)")
    p.add_argument("--form", choices=forms(), default=DEFAULT_FORM,
                   help="controller law (default: %(default)s; velocity = the paper's "
                        "literal eq. 3)")
    p.add_argument("--no-feedforward", action="store_true",
                   help="do not give the controller the steady-state map (temperature -> "
                        "input) from the identified steps")
    add_bench_arguments(p, "simulated bench for the realistic check (use the bench the models "
                           "came from)")
    p.add_argument("--no-bench-check", action="store_true",
                   help="skip the check on the simulated bench (linear checks only)")
    p.add_argument("-o", "--output", metavar="FILE",
                   help="write the switching_pi --params-file YAML here (only if the "
                        "specification is met)")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        spec = Specification(args.rise_time, args.overshoot, args.max_gain_ratio,
                             args.sample_time)
        models, bounds = load_models(args.models)
        check_bench_arguments(args)
        bench = None if args.no_bench_check else PlantParams(
            sensor_position=args.sensor_position, throttle_deg=float(args.throttle))
        controller = {"output_min": args.output_limits[0], "output_max": args.output_limits[1],
                      "hysteresis": args.hysteresis, "form": args.form,
                      "feedforward": not args.no_feedforward}
        print(f"tune {args.models}: {len(models)} region(s): "
              + "; ".join(f"{r.name}: {r.model.describe()}" for r in models))
        result = tune(models, bounds, spec, bench, args.seed, controller)
        print(format_report(models, result, spec))
        if not result.met:
            print("the specification cannot be met; no gains written:", file=sys.stderr)
            for problem in result.problems:
                print(f"  {problem}", file=sys.stderr)
            return EXIT_NOT_MET
        print("specification met in every region"
              + (" (linear and simulated bench)" if bench else " (linear)"))
        if args.output:
            lines = [f"switching_pi gains written by tune from {args.models}",
                     f"specification: {spec.describe()}"]
            for r in result.regions:
                lines.append(f"region {r.name}: linear rise {_fmt(r.linear.rise_time_s)} s, "
                             f"overshoot {_fmt(r.linear.overshoot_pct, '.1f')} %"
                             + (f"; bench rise {_fmt(r.bench.rise_time_s)} s, overshoot "
                                f"{_fmt(r.bench.overshoot_pct, '.1f')} %" if r.bench else ""))
            lines.append("Load with: --ros-args --params-file THIS_FILE (node: switching_pi)")
            path = write_yaml(args.output, switching_pi_parameters(result.config, result.form),
                              header="\n".join(lines))
            print(f"wrote {path}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
