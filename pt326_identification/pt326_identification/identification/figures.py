"""Figures of identification results: data against model, as the paper's Figs. 3-5.

Plain Python (matplotlib, Agg backend: no display needed). Region figures show each region's
samples with every structure's whole-record simulation over them (the state carried in from
the steps before); general figures the estimation and validation parts.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pt326_driver.ros.topics import ACTUATOR_COMMAND, APPLIED_COMMAND, TEMPERATURE, VOLTAGE

MODEL_STYLES = {"fo": ("tab:green", "--"), "fopdt": ("tab:red", "-"),
                "sopdt": ("tab:purple", ":"), "parallel": ("tab:blue", "-.")}


def model_vs_data_figure(path: str | Path, title: str, pieces, output_label: str,
                         input_label: str) -> Path:
    """One figure: measured output (dots) and each model's simulated output (lines) on top,
    the input below.

    ``pieces``: a list of ``(t, u, y, {structure: (label, y_model)})``, one per data segment
    (e.g. each step of a region), drawn on a common time axis.
    """
    fig, (ax_y, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(9, 6),
                                     gridspec_kw={"height_ratios": [3, 1]})
    labelled = set()
    for t, u, y, models in pieces:
        ax_y.plot(t, y, ".", ms=2.5, color="0.35",
                  label=None if "data" in labelled else "measured")
        labelled.add("data")
        for structure, (label, y_model) in models.items():
            colour, style = MODEL_STYLES.get(structure, ("tab:blue", "-"))
            ax_y.plot(t, y_model, style, color=colour, lw=1.6,
                      label=None if structure in labelled else label)
            labelled.add(structure)
        ax_u.step(t, u, where="post", color="k", lw=1.2)
    ax_y.set_title(title)
    ax_y.set_ylabel(axis_label(output_label))
    ax_y.grid(alpha=0.3)
    ax_y.legend(loc="best", fontsize=8)
    ax_u.set_ylabel(axis_label(input_label))
    ax_u.set_xlabel("time (s)")
    ax_u.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def axis_label(name: str) -> str:
    """A readable axis label for a signal name (a bag topic or a CSV column)."""
    known = {TEMPERATURE.in_namespace("/"): "temperature (°C)",
             ACTUATOR_COMMAND.in_namespace("/"): "heater command (V)",
             APPLIED_COMMAND.in_namespace("/"): "heater input applied (V)",
             VOLTAGE.in_namespace("/"): "measured signal (V)"}
    return known.get(name, name)




def _label(fit, percent: float) -> str:
    return f"{fit.name}: {fit.model.describe()} ({percent:.1f} %)"


def region_figures(directory: str | Path, record, models) -> list[Path]:
    """One figure per region of a :class:`step_identification.StepModels`."""
    out = []
    for r in models.regions:
        pieces = []
        for step in r.steps:
            lead = min(step.index, max(2, (step.end - step.index) // 20))  # a little before
            s = slice(step.index - lead, step.end + 1)
            u = np.r_[np.full(lead, step.before), np.full(step.end + 1 - step.index, step.after)]
            lines = {name: (_label(r.fits[name], r.fits[name].fit_percent), fit.y_hat[s])
                     for name, fit in models.fits.items()}
            pieces.append((record.t[s], u, record.y[s], lines))
        out.append(model_vs_data_figure(
            Path(directory) / f"region_{r.name}.png",
            f"Step response, region {r.name} ({r.condition()})", pieces,
            record.output_name, record.input_name))
    return out


def general_figures(directory: str | Path, record, g) -> list[Path]:
    """The estimation (and validation) part of a
    :class:`general_identification.GeneralModels`, mean removed."""
    from pt326_identification.identification.process_models import fit_percent, simulate

    out = []
    parts = [("estimation", g.estimation)] + ([("validation", g.validation)]
                                              if g.validation is not None else [])
    for label, s in parts:
        u = record.u[s] - record.u[s].mean()
        y = record.y[s] - record.y[s].mean()
        lines = {}
        for name, fit in g.fits.items():
            y_hat = simulate(fit.model, u, record.sample_time, 0.0, 0.0)
            lines[name] = (_label(fit, fit_percent(y, y_hat)), y_hat)
        out.append(model_vs_data_figure(
            Path(directory) / f"{label}.png",
            f"{label.capitalize()} data (samples {s.start + 1}-{s.stop}, mean removed)",
            [(record.t[s], u, y, lines)], record.output_name, record.input_name))
    return out
