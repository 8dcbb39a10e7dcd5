"""`identify`: regional models of the PT326 from a recorded experiment (the paper's eq. 2).

Plain Python (numpy, scipy, matplotlib); no ROS. Two methods.

**Steps** (the paper's section III). The input's steps are found (a change of more than
``step_threshold``, by default 2 % of the input's span) and each is put in the region of its
mid-level ``(u_before + u_after) / 2``, with the region bounds ``b`` (default 1 V and 2 V, as
eq. 2: region I is ``u < b1``, II ``b1 <= u < b2``, III ``u >= b2``). Per region, with all of its
steps fitted together, each from its own recorded initial condition (the output just before
the step, the system at rest at the previous input), by least-squares simulation error
(:mod:`model_fit`)::

    first order      G(s) = K / (tau s + 1)
    FOPDT            G(s) = K e^(-theta s) / (tau s + 1)
    SOPDT (option)   G(s) = K e^(-theta s) / ((tau1 s + 1)(tau2 s + 1))

    fit % = 100 (1 - ||y_model - y|| / ||y - mean(y)||)

A warning is given when a step was held for less than ``theta + 4 tau`` of the fitted model
(it had not settled: less than 98 % of the final value was seen, so K is an extrapolation),
when a step spans a region bound, when a region has no step, when a region's steps fitted
one by one disagree (K or tau more than 25 % apart: the dynamics depend on the level or the
direction, as on the PT326 whose time constant follows the input), and when a fit is below
``min_fit``.

**General input** (not clean steps, e.g. a random binary signal). One model for the whole
record: the mean is removed from input and output (each of the estimation and validation
parts separately), the system starts at rest there, and the model is fitted on the
estimation samples and checked on the validation samples by simulation (not prediction).

The models YAML (``-o``) names each region's FOPDT ``K``, ``tau``, ``theta`` (what ``tune``
reads), its fit, the input range and output range it was identified over and the operating
point (their middles), and the other structures' parameters.
"""

from __future__ import annotations

import argparse
import bisect
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cli_support import (InputError, parse_sample_range, rounded, run_command, write_yaml)
from .identification_figures import model_vs_data_figure, time_axis
from .model_fit import FitError, ModelFit, Segment, fit_model, simulate_segments
from .process_models import fit_percent, simulate
from .recorded_data import RecordedData, load_recording

DEFAULT_BOUNDS = (1.0, 2.0)
DEFAULT_MIN_FIT = 80.0
ROMAN = ("I", "II", "III", "IV", "V", "VI", "VII", "VIII", "IX", "X")
#: A step needs this many samples to be fitted (a shorter piece says nothing about its region).
MIN_STEP_SAMPLES = 10
SETTLED_TIME_CONSTANTS = 4.0  # 1 - e^-4 = 98 % of the final value


def region_name(index: int) -> str:
    """Region I, II, III, ... as the paper numbers them (index 0 = region I)."""
    return ROMAN[index] if index < len(ROMAN) else str(index + 1)


class IdentificationError(InputError):
    """A recording that cannot be identified as asked; the message says why."""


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


@dataclass
class RegionModels:
    """What one region's steps gave."""

    index: int  # 0 = region I
    lower: float | None  # region bounds on the input (None: open)
    upper: float | None
    steps: list[InputStep]
    fits: dict[str, ModelFit]
    initial_outputs: list[float]  # y just before each step
    input_range: tuple[float, float]
    output_range: tuple[float, float]
    warnings: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        return region_name(self.index)

    @property
    def operating_point(self) -> tuple[float, float]:
        return (sum(self.input_range) / 2, sum(self.output_range) / 2)

    def condition(self) -> str:
        if self.lower is None and self.upper is None:
            return "all u"
        if self.lower is None:
            return f"u < {self.upper:g}"
        if self.upper is None:
            return f"u >= {self.lower:g}"
        return f"{self.lower:g} <= u < {self.upper:g}"


@dataclass
class GeneralModels:
    """One model for a whole record with a general input."""

    fits: dict[str, ModelFit]  # fitted on the estimation part
    validation_percent: dict[str, float]
    estimation: slice
    validation: slice | None
    input_mean: float
    output_mean: float
    input_range: tuple[float, float]
    output_range: tuple[float, float]
    warnings: list[str] = field(default_factory=list)


# ---- steps and regions -------------------------------------------------------------------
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


def _initial_output(y: np.ndarray, step: InputStep, previous_index: int) -> float:
    """The output at rest before the step: the mean of the last few samples up to the step
    (y[index] itself is still the old response: the model is strictly proper)."""
    available = step.index - previous_index + 1
    n = max(1, min(10, available // 10))
    return float(np.mean(y[step.index - n + 1: step.index + 1]))


def identify_regions(record: RecordedData, bounds=DEFAULT_BOUNDS,
                     structures=("fo", "fopdt"), min_fit: float = DEFAULT_MIN_FIT,
                     step_threshold: float | None = None) -> list[RegionModels]:
    """Per region, the models of :func:`fit_model` fitted to that region's steps."""
    bounds = tuple(float(b) for b in bounds)
    if any(b2 <= b1 for b1, b2 in zip(bounds, bounds[1:])):
        raise IdentificationError(f"region bounds must increase, got {list(bounds)}")
    steps = find_steps(record.u, step_threshold)
    if not steps:
        raise IdentificationError(f"{record.source}: the input never steps; nothing to identify")
    ts, y = record.sample_time, record.y
    by_region: dict[int, list[tuple[InputStep, Segment]]] = {}
    notes: dict[int, list[str]] = {}
    previous = 0
    skipped = []
    for step in steps:
        n = step.end - step.index + 1
        if n < MIN_STEP_SAMPLES:
            skipped.append(step)
            previous = step.index
            continue
        region = region_of_level(step.mid_level, bounds)
        y0 = _initial_output(y, step, previous)
        segment = Segment(np.full(n, step.after), y[step.index: step.end + 1], step.before, y0)
        by_region.setdefault(region, []).append((step, segment))
        low, high = sorted((step.before, step.after))
        crossed = [b for b in bounds if low < b < high]
        if crossed:
            notes.setdefault(region, []).append(
                f"the step {step.before:g} -> {step.after:g} V at {record.t[step.index]:.1f} s "
                f"spans the region bound(s) {crossed} V; it is fitted in region "
                f"{region_name(region)} by its mid-level")
        previous = step.index
    if not by_region:
        raise IdentificationError(f"{record.source}: no step lasts {MIN_STEP_SAMPLES} samples")

    edges = [None, *bounds, None]
    results = []
    for region in range(len(bounds) + 1):
        items = by_region.get(region)
        if not items:
            continue
        segments = [seg for _, seg in items]
        fits = {}
        for structure in structures:
            try:
                fits[structure] = fit_model(structure, segments, ts)
            except FitError as exc:
                raise IdentificationError(f"region {region_name(region)}: {exc}") from None
        main = fits.get("fopdt") or next(iter(fits.values()))
        levels = [v for s, _ in items for v in (s.before, s.after)]
        finals = [seg.y_initial + main.model.K * (s.after - s.before) for s, seg in items]
        outs = [seg.y_initial for _, seg in items] + finals
        warnings = list(notes.get(region, []))
        for (step, seg) in items:
            held = (step.end - step.index) * ts
            model = main.model
            tau = getattr(model, "tau", None) or (model.tau1 + model.tau2)
            needed = model.theta + SETTLED_TIME_CONSTANTS * tau
            if held < needed:
                seen = 100 * (1 - math.exp(-max(held - model.theta, 0) / tau))
                warnings.append(
                    f"the step {step.before:g} -> {step.after:g} V at "
                    f"{record.t[step.index]:.1f} s was held {held:.1f} s, less than theta + "
                    f"4 tau = {needed:.1f} s: it had not settled (about {seen:.0f} % of the "
                    "final value seen), so K is extrapolated")
        if len(items) > 1 and "fopdt" in fits:
            warnings += _disagreement(items, ts, record)
        for structure, fit in fits.items():
            if not fit.fit_percent >= min_fit:
                warnings.append(f"poor {fit.name} fit: {fit.fit_percent:.1f} % "
                                f"(< {min_fit:g} %)")
        results.append(RegionModels(region, edges[region], edges[region + 1],
                                    [s for s, _ in items], fits,
                                    [seg.y_initial for _, seg in items],
                                    (min(levels), max(levels)), (min(outs), max(outs)),
                                    warnings))
    missing = [region_name(r) for r in range(len(bounds) + 1) if r not in by_region]
    if missing and results:
        results[0].warnings.append(f"no step in region(s) {', '.join(missing)}: no model there")
    for step in skipped:
        if step.end < len(record.u) - 1 or step.end - step.index > 1:
            results[0].warnings.append(
                f"the step {step.before:g} -> {step.after:g} V at {record.t[step.index]:.1f} s "
                f"is shorter than {MIN_STEP_SAMPLES} samples and was not used")
    return results


def _disagreement(items, ts, record, tolerance: float = 0.25) -> list[str]:
    """A warning when a region's steps, fitted one by one, give different K or tau (the
    dynamics depend on the level or the direction within the region)."""
    single = [(step, fit_model("fopdt", [seg], ts).model) for step, seg in items]
    ks = [m.K for _, m in single]
    taus = [m.tau for _, m in single]
    if max(ks) <= (1 + tolerance) * min(ks) and max(taus) <= (1 + tolerance) * min(taus):
        return []
    each = "; ".join(f"{s.before:g} -> {s.after:g} V at {record.t[s.index]:.0f} s: K {m.K:.3g}, "
                     f"tau {m.tau:.3g} s" for s, m in single)
    return [f"the region's steps disagree ({each}): the dynamics depend on the level or the "
            "direction within the region, so one model fits them only on average"]


# ---- general input -----------------------------------------------------------------------
def identify_general(record: RecordedData, estimation: slice | None = None,
                     validation: slice | None = None, structures=("fopdt",),
                     min_fit: float = DEFAULT_MIN_FIT) -> GeneralModels:
    """One model fitted on ``estimation`` (default: all) and checked on ``validation``; each
    part has its mean removed and starts at rest there."""
    n = len(record)
    est = estimation or slice(0, n)
    ts = record.sample_time

    def part(s: slice) -> Segment:
        u, y = record.u[s], record.y[s]
        if len(u) < MIN_STEP_SAMPLES:
            raise IdentificationError(f"samples {s.start + 1}-{s.stop} are too few to use")
        return Segment(u - u.mean(), y - y.mean(), 0.0, 0.0)

    est_seg = part(est)
    val_seg = part(validation) if validation is not None else None
    fits, val = {}, {}
    for structure in structures:
        try:
            fits[structure] = fit_model(structure, [est_seg], ts)
        except FitError as exc:
            raise IdentificationError(str(exc)) from None
        if val_seg is not None:
            y_hat = simulate_segments(fits[structure].model, [val_seg], ts)[0]
            val[structure] = fit_percent(val_seg.y, y_hat)
    warnings = []
    for structure, fit in fits.items():
        got = val.get(structure, fit.fit_percent)
        if not got >= min_fit:
            warnings.append(f"poor {fit.name} fit: {got:.1f} % (< {min_fit:g} %)")
    u, y = record.u[est], record.y[est]
    return GeneralModels(fits, val, est, validation, float(u.mean()), float(y.mean()),
                         (float(u.min()), float(u.max())), (float(y.min()), float(y.max())),
                         warnings)


def choose_method(record: RecordedData, threshold: float | None = None) -> str:
    """``steps`` for a staircase-like input (few changes, each held at least 50 samples),
    else ``general``."""
    steps = find_steps(record.u, threshold)
    if not steps:
        return "general"
    held = [s.end - s.index for s in steps if s.end < len(record.u) - 1]
    return "steps" if len(steps) <= 50 and (not held or np.median(held) >= 50) else "general"


# ---- reports -----------------------------------------------------------------------------
def format_eq2(regions: list[RegionModels], structure: str = "fopdt") -> str:
    """The regional models in the form of the paper's eq. (2)."""
    rows = []
    for r in regions:
        fit = r.fits.get(structure) or r.fits[next(iter(r.fits))]
        rows.append((f"G_{r.name}(s) = {fit.model.describe()}", f"for {r.condition()}",
                     f"fit {fit.fit_percent:5.1f} %"))
    width = max(len(a) for a, _, _ in rows)
    lines = []
    for i, (a, b, c) in enumerate(rows):
        lead = "P ~ { " if i == 0 else "      "
        lines.append(f"{lead}{a:<{width}}   {b:<18} {c}")
    return "\n".join(lines)


def format_table(regions: list[RegionModels]) -> str:
    lines = ["  region  model                      K        tau (s)   theta (s)  fit %",
             "  " + "-" * 72]
    for r in regions:
        for structure, fit in r.fits.items():
            m = fit.model
            tau = f"{m.tau:9.3f}" if hasattr(m, "tau") else f"{m.tau1:.3f},{m.tau2:.3f}"
            lines.append(f"  {r.name:<6}  {fit.name:<25} {m.K:7.3f}  {tau:>9}  "
                         f"{m.theta:9.3f}  {fit.fit_percent:6.1f}")
    return "\n".join(lines)


def _model_entry(fit: ModelFit) -> dict:
    out = {k: rounded(v) for k, v in fit.model.as_dict().items()}
    out["fit_percent"] = rounded(fit.fit_percent, 4)
    return out


def regions_yaml(record: RecordedData, regions: list[RegionModels], bounds) -> dict:
    entries = []
    for r in regions:
        main = r.fits.get("fopdt")
        entry = {"region": r.name,
                 "input_bounds": [r.lower, r.upper],
                 "input_range": [rounded(v) for v in r.input_range],
                 "output_range": [rounded(v) for v in r.output_range],
                 "operating_point": {"input": rounded(r.operating_point[0]),
                                     "output": rounded(r.operating_point[1])}}
        if main is not None:
            entry.update(K=rounded(main.model.K), tau=rounded(main.model.tau),
                         theta=rounded(main.model.theta),
                         fit_percent=rounded(main.fit_percent, 4))
        names = {"fo": "first_order", "fopdt": "fopdt", "sopdt": "sopdt"}
        for structure, fit in r.fits.items():
            entry[names[structure]] = _model_entry(fit)
        entry["steps"] = [{"time": rounded(record.t[s.index]), "from": rounded(s.before),
                           "to": rounded(s.after), "initial_output": rounded(y0)}
                          for s, y0 in zip(r.steps, r.initial_outputs)]
        entry["warnings"] = list(r.warnings)
        entries.append(entry)
    return {"source": record.source, "method": "steps", "sample_time": record.sample_time,
            "input": record.input_name, "output": record.output_name,
            "region_bounds": [float(b) for b in bounds], "regions": entries}


def general_yaml(record: RecordedData, g: GeneralModels) -> dict:
    main = g.fits.get("fopdt") or next(iter(g.fits.values()))
    entry = {"region": "all", "input_bounds": [None, None],
             "input_range": [rounded(v) for v in g.input_range],
             "output_range": [rounded(v) for v in g.output_range],
             "operating_point": {"input": rounded(g.input_mean), "output": rounded(g.output_mean)}}
    if "fopdt" in g.fits:
        entry.update(K=rounded(main.model.K), tau=rounded(main.model.tau),
                     theta=rounded(main.model.theta), fit_percent=rounded(main.fit_percent, 4))
    for structure, fit in g.fits.items():
        e = _model_entry(fit)
        if structure in g.validation_percent:
            e["validation_fit_percent"] = rounded(g.validation_percent[structure], 4)
        entry[{"fo": "first_order"}.get(structure, structure)] = e
    entry["warnings"] = list(g.warnings)
    est = g.estimation
    val = g.validation
    return {"source": record.source, "method": "general", "sample_time": record.sample_time,
            "input": record.input_name, "output": record.output_name,
            "estimation_samples": [est.start + 1, est.stop],
            "validation_samples": None if val is None else [val.start + 1, val.stop],
            "mean_removed": True, "region_bounds": [], "regions": [entry]}


def region_figures(directory: str | Path, record: RecordedData,
                   regions: list[RegionModels]) -> list[Path]:
    out = []
    for r in regions:
        pieces = []
        for step, y0 in zip(r.steps, r.initial_outputs):
            lead = min(step.index, max(2, (step.end - step.index) // 20))  # a little before
            s = slice(step.index - lead, step.end + 1)
            t = record.t[s]
            u = np.r_[np.full(lead, step.before), np.full(step.end + 1 - step.index, step.after)]
            models = {}
            for structure, fit in r.fits.items():
                models[structure] = (f"{fit.name}: {fit.model.describe()} "
                                     f"({fit.fit_percent:.1f} %)",
                                     simulate(fit.model, u, record.sample_time, step.before,
                                              y0))
            pieces.append((t, u, record.y[s], models))
        out.append(model_vs_data_figure(
            Path(directory) / f"region_{r.name}.png",
            f"Step response, region {r.name} ({r.condition()})", pieces,
            record.output_name, record.input_name))
    return out


def general_figures(directory: str | Path, record: RecordedData, g: GeneralModels) -> list[Path]:
    out = []
    parts = [("estimation", g.estimation)] + ([("validation", g.validation)]
                                              if g.validation is not None else [])
    for label, s in parts:
        u = record.u[s] - record.u[s].mean()
        y = record.y[s] - record.y[s].mean()
        t = time_axis(len(u), record.sample_time, record.t[s][0])
        models = {}
        for structure, fit in g.fits.items():
            y_hat = simulate(fit.model, u, record.sample_time, 0.0, 0.0)
            models[structure] = (f"{fit.name}: {fit.model.describe()} "
                                 f"({fit_percent(y, y_hat):.1f} %)", y_hat)
        out.append(model_vs_data_figure(
            Path(directory) / f"{label}.png",
            f"{label.capitalize()} data (samples {s.start + 1}-{s.stop}, mean removed)",
            [(t, u, y, models)], record.output_name, record.input_name))
    return out


# ---- command -----------------------------------------------------------------------------
def _parse(argv):
    p = argparse.ArgumentParser(
        prog="identify",
        description="Identify regional models K e^(-theta s)/(tau s + 1) (and K/(tau s + 1), "
                    "optionally a second-order-plus-dead-time model) from a recording: a "
                    "rosbag2 bag directory (MCAP or sqlite3) or a CSV t,u,y. Prints the "
                    "models in the form of the paper's eq. (2); writes them as YAML for "
                    "`tune`.")
    p.add_argument("recording", help="bag directory (e.g. runs/step_test/bag) or CSV file")
    p.add_argument("--method", choices=("auto", "steps", "general"), default="auto",
                   help="steps: per-region step fits; general: one model for any input, "
                        "estimated and validated on sample ranges; auto: steps for a "
                        "staircase-like input (default)")
    p.add_argument("--bounds", type=float, nargs="*", default=list(DEFAULT_BOUNDS),
                   metavar="V", help="region bounds on the input (default: %(default)s)")
    p.add_argument("--sopdt", action="store_true",
                   help="also fit a second-order-plus-dead-time model")
    p.add_argument("--estimate", metavar="FIRST-LAST",
                   help="general method: estimation samples, 1-based inclusive (default: all)")
    p.add_argument("--validate", metavar="FIRST-LAST",
                   help="general method: validation samples, 1-based inclusive")
    p.add_argument("--min-fit", type=float, default=DEFAULT_MIN_FIT,
                   help="warn below this fit %% (default: %(default)s)")
    p.add_argument("--step-threshold", type=float, default=None, metavar="V",
                   help="smallest input change that is a step (default: 2%% of the span)")
    p.add_argument("--input-topic", default="/actuator_command", help="bag: input topic")
    p.add_argument("--output-topic", default="/temperature", help="bag: output topic")
    p.add_argument("--figures", metavar="DIR", help="write a figure per region here")
    p.add_argument("-o", "--output", metavar="FILE", help="write the models YAML here")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = _parse(sys.argv[1:] if argv is None else argv)

    def body() -> int:
        if not all(math.isfinite(b) for b in args.bounds):
            raise InputError("--bounds must be finite numbers")
        if not (0 <= args.min_fit <= 100):
            raise InputError("--min-fit must be a percentage 0..100")
        if args.step_threshold is not None and not args.step_threshold > 0:
            raise InputError("--step-threshold must be positive")
        record = load_recording(args.recording, args.input_topic, args.output_topic)
        method = args.method
        if method == "auto":
            method = choose_method(record, args.step_threshold)
        print(f"identify {record.source}: {len(record)} samples, Ts {record.sample_time:g} s, "
              f"method {method}")
        for note in record.notes:
            print(f"  note: {note}")
        structures = ("fo", "fopdt") + (("sopdt",) if args.sopdt else ())
        if method == "steps":
            if args.estimate or args.validate:
                raise InputError("--estimate/--validate are for --method general")
            regions = identify_regions(record, args.bounds, structures, args.min_fit,
                                       args.step_threshold)
            print(format_eq2(regions))
            print()
            print(format_table(regions))
            data = regions_yaml(record, regions, args.bounds)
            warnings = [(r.name, w) for r in regions for w in r.warnings]
            for name, w in warnings:
                print(f"  warning (region {name}): {w}")
            figures = region_figures(args.figures, record, regions) if args.figures else []
        else:
            est = parse_sample_range(args.estimate, len(record), "--estimate") \
                if args.estimate else None
            val = parse_sample_range(args.validate, len(record), "--validate") \
                if args.validate else None
            g = identify_general(record, est, val, structures, args.min_fit)
            e = g.estimation
            print(f"  estimation samples {e.start + 1}-{e.stop}"
                  + (f", validation {val.start + 1}-{val.stop}" if val else "")
                  + ", mean removed, simulation from rest")
            for structure, fit in g.fits.items():
                v = g.validation_percent.get(structure)
                print(f"  {fit.name:<25} G(s) = {fit.model.describe():<40} fit "
                      f"{fit.fit_percent:5.1f} % (estimation)"
                      + (f", {v:5.1f} % (validation)" if v is not None else ""))
            for w in g.warnings:
                print(f"  warning: {w}")
            data = general_yaml(record, g)
            figures = general_figures(args.figures, record, g) if args.figures else []
        if args.output:
            path = write_yaml(args.output, data, header=(
                f"Models identified by identify from {record.source} ({method} method)\n"
                "Each region: FOPDT K e^(-theta s)/(tau s + 1) (K, tau, theta; s and "
                "output/input units), fit %, input range and operating point.\n"
                "Next: tune THIS_FILE"))
            print(f"wrote {path}")
        for f in figures:
            print(f"wrote {f}")
        return 0

    return run_command(body)


if __name__ == "__main__":
    raise SystemExit(main())
