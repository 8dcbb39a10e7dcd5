"""The closed-loop figure in the style of the paper's Figs. 7-8. Plain Python (matplotlib)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pt326_sim.facts import REGION_BOUNDS

REGION_COLOURS = {1: "#dbe9f6", 2: "#fde7c8", 3: "#f6d5d5"}
REGION_NAMES = {1: "region I", 2: "region II", 3: "region III"}


def _region_spans(t: np.ndarray, region: np.ndarray):
    """(start, end, region) for each run of the same active region."""
    if len(t) == 0:
        return []
    cuts = np.flatnonzero(np.diff(region) != 0) + 1
    starts, ends = np.r_[0, cuts], np.r_[cuts, len(t) - 1]
    return [(t[a], t[b], int(region[a])) for a, b in zip(starts, ends)]


def closed_loop_figure(path: str | Path, temperature, setpoint, command, region,
                       bounds=REGION_BOUNDS, title="Switching PI control of the PT326 (simulated)"):
    """Temperature with its reference (top) and the actuator with the active region (bottom).

    Each argument is a ``Series``-like object with ``t`` and ``y`` arrays.
    """
    fig, (ax_t, ax_u) = plt.subplots(2, 1, sharex=True, figsize=(10, 7),
                                     gridspec_kw={"height_ratios": [3, 2]})
    ax_t.plot(setpoint.t, setpoint.y, "k--", lw=1.2, label="reference")
    ax_t.plot(temperature.t, temperature.y, color="tab:red", lw=0.9, label="temperature")
    ax_t.set_ylabel("temperature (°C)")
    ax_t.set_title(title)
    ax_t.grid(alpha=0.3)
    ax_t.legend(loc="upper right")

    seen = set()
    for a, b, reg in _region_spans(np.asarray(region.t), np.asarray(region.y)):
        label = REGION_NAMES.get(reg) if reg not in seen else None
        seen.add(reg)
        ax_u.axvspan(a, b, color=REGION_COLOURS.get(reg, "#eeeeee"), lw=0, label=label)
    ax_u.plot(command.t, command.y, color="tab:blue", lw=0.8, label="actuator")
    for bound in bounds:
        ax_u.axhline(bound, color="grey", ls=":", lw=1)
    ax_u.set_ylabel("actuator (DAQ V)")
    ax_u.set_xlabel("time (s)")
    ax_u.set_ylim(-0.1, 4.3)
    ax_u.grid(alpha=0.3)
    handles, labels = ax_u.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: (labels[i] == "actuator", labels[i]))
    ax_u.legend([handles[i] for i in order], [labels[i] for i in order], loc="upper right",
                ncol=4, fontsize="small")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
