"""Phase 1 of ``commission`` and the reach checks (after the experiment's first stage, and
after its final fit): a bench at rest whose sensor makes sense, a profile the bench can serve.
Plain Python; no ROS."""

from __future__ import annotations

import math

import numpy as np

from pt326_identification.cli_support import InputError
from pt326_identification.commissioning.experiment import paper_prior, scaled_prior
from pt326_identification.commissioning.session import Bench
from pt326_identification.identification.heater_fit import fit_heater_model
from pt326_sim.facts import SAMPLE_TIME as TS

REST_CHECK_S = 5.0
REST_SLOPE = 0.05  # degC/s: steadier than this is at rest
PLAUSIBLE_REST = (5.0, 45.0)  # degC: a PT326 at rest with the heater off
REACH_MARGIN = 1.0  # degC above the profile's top the heater must reach
#: degC: how far below a unit's true reach the estimate after stage 1 may be (its map above
#: 2 V is the paper's shape scaled to the first fit): from 3.98 degC low to 3.08 degC high on
#: 63 units (``bench/commissioning_reach.py``), so stage 1 refuses only a bench short by more
#: than this; one short by less runs the experiment (never past the trip limit) and the
#: final fit, on its own map, decides
REACH_EXTRAPOLATION = 5.0
#: degC the profile's lowest setpoint must be above the room: three standard errors of the
#: rest's mean (5 s at 10 Hz, the PT326's 0.05 degC of noise: 0.007 degC), so a setpoint the
#: heater could only hold at 0 V is refused; any one above it is held by a small input (a
#: room 0.07 degC below the main job's 35 degC was refused at 0.1, and commissions)
FLOOR_MARGIN = 0.02


def pre_checks(bench: Bench, limit: float, profile_top: float) -> float:
    """Phase 1: the ambient (degC) of a bench at rest whose sensor makes sense."""
    if profile_top > limit:
        raise InputError(f"the profile's top {profile_top:g} degC is above {limit:g} degC (the "
                         "trip limit less its reset margin): lower the profile or raise the "
                         "trip limit")
    _, y = bench.run((0.0,), (REST_CHECK_S,))
    lo, hi = PLAUSIBLE_REST
    if not np.all(np.isfinite(y)) or not lo <= float(np.median(y)) <= hi:
        raise InputError(f"the sensor reads {float(np.median(y)):.1f} degC at rest with the "
                         f"heater off, outside {lo:g}..{hi:g} degC: check the sensor and the "
                         "calibration")
    slope = float(np.polyfit(np.arange(len(y)) * TS, y, 1)[0])
    if abs(slope) > REST_SLOPE:
        raise InputError(f"the bench is not at rest: its temperature moves {slope:+.2f} "
                         "degC/s with the heater off; wait until it is steady")
    return float(np.mean(y))


def floor_check(ambient: float, setpoints, limit: float) -> None:
    """Phase 1: a heater can only heat: every setpoint must be above the room's ambient."""
    low = min(setpoints)
    if low < ambient + FLOOR_MARGIN:
        top = math.floor(min(max(setpoints), limit))
        raise InputError(f"the bench is at {ambient:.1f} degC at rest: the profile's "
                         f"{low:g} degC cannot be held (the heater only heats); a profile it "
                         f"can serve starts at least {FLOOR_MARGIN:g} degC above the room (e.g. "
                         f"--setpoints {' '.join(str(v) for v in _reachable(top, ambient))})")


def reach_check(first_u, first_y, ambient: float, profile_top: float, limit: float) -> None:
    """After stage 1: refuse a bench that cannot reach the profile's top even if its map above
    2 V rises :data:`REACH_EXTRAPOLATION` more than the paper's shape scaled to the first fit
    says (the final fit decides the rest: :func:`final_reach_check`)."""
    prior = scaled_prior(fit_heater_model(first_u, first_y, TS).model, paper_prior(ambient))
    highest = float(prior.steady_state(prior.input_max))
    if highest + REACH_EXTRAPOLATION < profile_top + REACH_MARGIN:
        _refuse(highest, profile_top, limit, ambient)


def final_reach_check(model, ambient: float, profile_top: float, limit: float) -> None:
    """After the experiment (3 V and the heater's limit measured): can the heater at its
    limit hold the profile's top with :data:`REACH_MARGIN` to spare?"""
    highest = float(model.steady_state(model.input_max))
    if highest < profile_top + REACH_MARGIN:
        _refuse(highest, profile_top, limit, ambient)


def _refuse(highest: float, profile_top: float, limit: float, ambient: float):
    top = math.floor(min(highest - REACH_MARGIN, limit))
    raise InputError(f"this bench reaches about {highest:.1f} degC with the heater at its "
                     f"limit, short of the profile's {profile_top:g} degC: a profile it "
                     f"can reach tops at {top} degC (e.g. --setpoints "
                     f"{' '.join(str(v) for v in _reachable(top, ambient))})")


def _reachable(top: float, ambient: float) -> list[int]:
    lo = math.ceil(ambient + 3)
    mid = round((lo + top) / 2)
    return [lo, mid, int(top), mid, lo]
