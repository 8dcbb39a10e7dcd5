"""The exact response of regional models to a staircase, with the state carried across steps
and across region switches. No ROS.

A staircase is a list of input steps ``du_i`` at ``t_i``; step ``i`` belongs to a region
``r_i`` (by its mid-level, as in the paper) whose model (one structure for all regions, see
:mod:`process_models`) has steady-state gains ``g_r`` (one per state), dead time
``theta_r`` and relaxation (time constants). Step ``i`` takes effect at ``t_i + theta_r``:
there the steady state the states head for moves by ``g_r du_i`` and the states relax
towards it with region ``r_i``'s time constants, from wherever they were (the state is
carried, not reset: an unsettled step is no problem)::

    x_ss <- x_ss + g_r du_i,    x(t) = x_ss + relax_r(x(t_e) - x_ss, t - t_e)    (t >= t_e)

With one region this is the superposition of step responses from the first sample's steady
state, exactly (closed form at the sample times, any fractional dead time); its cost is linear
in the number of samples, plus a little per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StepEvent:
    time: float  # s from the first sample, when the input stepped
    amplitude: float  # du
    region: int  # index into the models


def switched_response(models, events: list[StepEvent], times: np.ndarray,
                      y_initial: float) -> np.ndarray:
    """The output at ``times`` (s from the first sample, increasing; all samples or any
    subset) of the regional ``models`` (a list or dict by region) under the input steps
    ``events``, from rest with output ``y_initial``."""
    effective = sorted(((e.time + models[e.region].theta, e) for e in events),
                       key=lambda p: p[0])
    t = np.asarray(times, dtype=float)
    y = np.full(len(t), float(y_initial))
    first = models[effective[0][1].region] if effective else None
    if first is None:
        return y
    x = first.rest_state(y_initial)
    x_ss = x.copy()
    for i, (t_e, event) in enumerate(effective):
        model = models[event.region]
        x_ss = x_ss + model.steady_gains() * event.amplitude
        t_next = effective[i + 1][0] if i + 1 < len(effective) else np.inf
        lo, hi = np.searchsorted(t, [t_e, t_next], side="left")
        dev = x - x_ss
        if hi > lo:
            y[lo:hi] = model.output(x_ss[:, None] + model.relax(dev, t[lo:hi] - t_e))
        if np.isfinite(t_next):
            x = x_ss + model.relax(dev, t_next - t_e)[:, 0]
    return y
