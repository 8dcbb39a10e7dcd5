"""One model for a whole record with any input (e.g. a random binary signal). No ROS.

The mean is removed from input and output (each of the estimation and validation parts
separately), the system starts at rest there, and every structure asked for is fitted on the
estimation samples (:func:`model_fit.fit_model`: the exact ZOH recursion, linear cost) and
checked on the validation samples by simulation (not prediction). With several candidate
structures the best validation fit after a penalty per parameter wins (:mod:`fit_statistics`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from pt326_identification.identification.fit_statistics import choose_structure
from pt326_identification.identification.input_steps import MIN_STEP_SAMPLES
from pt326_identification.identification.model_structures import CANDIDATES, structure
from pt326_identification.identification.output_error_fit import (
    FitError,
    ModelFit,
    Segment,
    fit_model,
    simulate_segments,
)
from pt326_identification.identification.process_models import fit_percent
from pt326_identification.identification.recorded_data import RecordedData
from pt326_identification.identification.regional_models import (
    DEFAULT_MIN_FIT,
    FOPDT_FLAG_POINTS,
    LONG_FIT_SAMPLES,
    IdentificationError,
)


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
    chosen: str = "fopdt"
    why: str = ""

    def score(self, name: str) -> float:
        """The validation fit when there is a validation part, else the estimation fit."""
        return self.validation_percent.get(name, self.fits[name].fit_percent)


def _part(record: RecordedData, s: slice) -> Segment:
    u, y = record.u[s], record.y[s]
    if len(u) < MIN_STEP_SAMPLES:
        raise IdentificationError(f"samples {s.start + 1}-{s.stop} are too few to use")
    return Segment(u - u.mean(), y - y.mean(), 0.0, 0.0)


def _fit_each(record, est_seg, val_seg, structures, progress):
    fits, val = {}, {}
    ts = record.sample_time
    for name in structures:
        t0 = time.perf_counter()
        long = len(est_seg.u) > LONG_FIT_SAMPLES and progress
        if long:
            progress(f"  fitting {name} on {len(est_seg.u):,} samples ...")
        try:
            fits[name] = fit_model(name, [est_seg], ts)
        except FitError as exc:
            raise IdentificationError(str(exc)) from None
        if long:
            progress(f"  ... {name} done in {time.perf_counter() - t0:.1f} s")
        if val_seg is not None:
            y_hat = simulate_segments(fits[name].model, [val_seg], ts)[0]
            val[name] = fit_percent(val_seg.y, y_hat)
    return fits, val


def _warnings(g: GeneralModels, min_fit: float) -> list[str]:
    out = []
    best = g.score(g.chosen)
    if not best >= min_fit:
        out.append(f"poor {g.fits[g.chosen].name} fit: {best:.1f} % (< {min_fit:g} %, "
                   "--min-fit)")
    if "fopdt" in g.fits and g.chosen != "fopdt" and (
            best - g.score("fopdt") >= FOPDT_FLAG_POINTS or not g.score("fopdt") >= min_fit):
        out.append(f"FOPDT fits {g.score('fopdt'):.1f} % against {best:.1f} % for "
                   f"{g.fits[g.chosen].name}: one lag with dead time misses part of these "
                   "dynamics, and tune designs its start on FOPDT")
    return out


def identify_general(record: RecordedData, estimation: slice | None = None,
                     validation: slice | None = None, structures=("fopdt",),
                     min_fit: float = DEFAULT_MIN_FIT, progress=None) -> GeneralModels:
    """Every structure fitted on ``estimation`` (default: all) and checked on
    ``validation``; each part has its mean removed and starts at rest there."""
    est = estimation or slice(0, len(record))
    est_seg = _part(record, est)
    val_seg = _part(record, validation) if validation is not None else None
    fits, val = _fit_each(record, est_seg, val_seg, structures, progress)
    u, y = record.u[est], record.y[est]
    g = GeneralModels(fits, val, est, validation, float(u.mean()), float(y.mean()),
                      (float(u.min()), float(u.max())), (float(y.min()), float(y.max())))
    candidates = [n for n in structures if n in CANDIDATES] or list(structures)
    if len(candidates) == 1:
        g.chosen, g.why = candidates[0], f"{candidates[0]} (the only structure asked for)"
    else:
        g.chosen, g.why = choose_structure({n: (g.score(n), structure(n).size)
                                            for n in candidates})
    g.warnings = _warnings(g, min_fit)
    return g
