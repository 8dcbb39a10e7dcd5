"""What `identify` prints: the models in the form of the paper's eq. (2), a table per
structure with standard errors, the choice of structure and why. No ROS."""

from __future__ import annotations

import math

from pt326_identification.identification.output_error_fit import ModelFit
from pt326_identification.identification.regional_models import RegionModels, StepModels
from pt326_identification.identification.single_model import GeneralModels


def format_eq2(regions: list[RegionModels], structure: str | None = None) -> str:
    """The regional models in the form of the paper's eq. (2) (default: the chosen one)."""
    rows = []
    for r in regions:
        fit = r.fits.get(structure or r.chosen) or r.fits[next(iter(r.fits))]
        rows.append((f"G_{r.name}(s) = {fit.model.describe()}", f"for {r.condition()}",
                     f"fit {fit.fit_percent:5.1f} %"))
    width = max(len(a) for a, _, _ in rows)
    lines = []
    for i, (a, b, c) in enumerate(rows):
        lead = "P ~ { " if i == 0 else "      "
        lines.append(f"{lead}{a:<{width}}   {b:<18} {c}")
    return "\n".join(lines)


def _value(v: float) -> str:
    return f"{v:.4g}"


def with_errors(fit: ModelFit) -> str:
    """``K 9.43 ± 0.13, tau 6.44 ± 0.17, ...`` (± one standard error)."""
    parts = []
    for name, value in fit.model.as_dict().items():
        se = fit.std_errors.get(name)
        err = ("(fixed)" if se is None else "not determined" if not math.isfinite(se)
               else f"± {se:.2g}")
        parts.append(f"{name} {_value(value)} {err}")
    return ", ".join(parts)


def format_table(regions: list[RegionModels]) -> str:
    lines = ["  region  structure                          fit %   model (± one standard error)",
             "  " + "-" * 96]
    for r in regions:
        for name, fit in r.fits.items():
            mark = "*" if name == r.chosen else " "
            lines.append(f"  {r.name:<6}  {fit.name:<33}{mark} {fit.fit_percent:6.1f}   "
                         f"{fit.model.describe()}")
            lines.append(f"  {'':<6}  {'':<33}  {'':>6}   {with_errors(fit)}")
    return "\n".join(lines)


def step_report(models: StepModels) -> list[str]:
    lines = [format_eq2(models.regions), "", format_table(models.regions), "",
             f"  chosen: {models.why}"]
    if models.written_bounds != list(models.bounds):
        lines.append("  region bounds written: "
                     + (", ".join(f"{b:g}" for b in models.written_bounds) or "none (one "
                        "region)"))
    for note in models.notes:
        lines.append(f"  note: {note}")
    for r in models.regions:
        for note in r.notes:
            lines.append(f"  note (region {r.name}): {note}")
    for w in models.warnings:
        lines.append(f"  warning: {w}")
    for r in models.regions:
        for w in r.warnings:
            lines.append(f"  warning (region {r.name}): {w}")
    return lines


def general_report(g: GeneralModels) -> list[str]:
    e, v = g.estimation, g.validation
    lines = [f"  estimation samples {e.start + 1}-{e.stop}"
             + (f", validation {v.start + 1}-{v.stop}" if v else "")
             + ", mean removed, simulation from rest"]
    for name, fit in g.fits.items():
        val = g.validation_percent.get(name)
        mark = "*" if name == g.chosen else " "
        lines.append(f" {mark}{fit.name:<33} G(s) = {fit.model.describe():<44} fit "
                     f"{fit.fit_percent:5.1f} % (estimation)"
                     + (f", {val:5.1f} % (validation)" if val is not None else ""))
        lines.append(f"   {'':<33} {with_errors(fit)}")
        lines.append(f"   {'':<33} {fit.whiteness.describe()}")
    lines.append(f"  chosen: {g.why}")
    lines += [f"  warning: {w}" for w in g.warnings]
    return lines
