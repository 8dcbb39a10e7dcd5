"""What `tune` reads from the models file `identify` wrote, and whether it is fit to tune.
No ROS.

Per region: the FOPDT ``K``, ``tau``, ``theta`` (the design's start), the chosen structure's
model (what the design is optimised and checked on), its fit, the identified output range,
the steady points of the steps (for the feedforward map), and identify's warnings. For the
file: the region bounds, the plant (``pt326`` or ``other``: where the gains are checked),
the units, and the warnings about the whole record.

:func:`quality_problems` is the gate: a region whose fit is below ``--min-fit``, or any
warning from identify, stops `tune` (``--force`` makes it go on, loudly).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from pt326_identification.cli_support import InputError, read_yaml
from pt326_identification.identification.process_models import (
    FirstOrderModel,
    SecondOrderModel,
    TwoLagModel,
)
from pt326_identification.identification.regional_models import DEFAULT_MIN_FIT
from pt326_identification.tuning.model_plant import RegionalModels

__all__ = ["DEFAULT_MIN_FIT", "ModelsFile", "RegionModel", "TuningError", "load_models",
           "quality_problems"]

CHECK_STEP = (0.35, 0.65)  # the check steps across this part of each output range
BUILDERS = {"fopdt": lambda d: FirstOrderModel(d["K"], d["tau"], d.get("theta", 0.0)),
            "first_order": lambda d: FirstOrderModel(d["K"], d["tau"], 0.0),
            "sopdt": lambda d: SecondOrderModel(d["K"], d["tau1"], d["tau2"], d["theta"]),
            "parallel": lambda d: TwoLagModel(d["K_fast"], d["tau_fast"], d["K_slow"],
                                              d["tau_slow"], d["theta"])}
YAML_KEY = {"fo": "first_order", "fopdt": "fopdt", "sopdt": "sopdt", "parallel": "parallel"}


class TuningError(InputError):
    """Models or a specification that cannot be used; the message says why."""


@dataclass(frozen=True)
class RegionModel:
    name: str
    model: FirstOrderModel
    output_range: tuple[float, float] | None  # the region was identified over this
    #: (input, steady output) at the ends of the region's steps: where each step started
    #: and where it settles (that plus K times the step)
    steady_points: tuple[tuple[float, float], ...] = ()
    design: object | None = None  # the chosen structure's model (default: ``model``)
    fit_percent: float | None = None  # the chosen structure's fit, as identify reported it
    warnings: tuple[str, ...] = ()
    operating_point: tuple[float, float] | None = None  # (input, output) identified about

    @property
    def design_model(self):
        return self.design if self.design is not None else self.model

    def check_step(self) -> tuple[float, float] | None:
        if self.output_range is None:
            return None
        lo, hi = self.output_range
        return lo + CHECK_STEP[0] * (hi - lo), lo + CHECK_STEP[1] * (hi - lo)


@dataclass(frozen=True)
class ModelsFile:
    path: str
    regions: list[RegionModel]
    bounds: tuple[float, ...]
    plant: str  # "pt326" or "other"
    warnings: tuple[str, ...]
    input_unit: str
    output_unit: str

    def regional(self) -> RegionalModels:
        """The regions' design models as a plant, at rest where the first step started."""
        points = [p for r in self.regions for p in r.steady_points]
        points += [r.operating_point for r in self.regions if r.operating_point is not None]
        u0, y0 = points[0] if points else (0.0, 0.0)
        return RegionalModels(tuple(r.design_model for r in self.regions), self.bounds, u0, y0)


def _fopdt(path, name: str, entry: dict) -> FirstOrderModel:
    try:
        k, tau = float(entry["K"]), float(entry["tau"])
        theta = float(entry.get("theta", 0.0) or 0.0)
    except (KeyError, TypeError, ValueError):
        raise TuningError(f"{path}: region {name} needs numbers K, tau (and theta)") from None
    if not all(math.isfinite(v) for v in (k, tau, theta)):
        raise TuningError(f"{path}: region {name}: K, tau, theta must be finite")
    if k <= 0:
        raise TuningError(f"{path}: region {name}: K = {k:g}; a PI for the heater needs a "
                          "positive process gain")
    if tau <= 0 or theta < 0:
        raise TuningError(f"{path}: region {name}: need tau > 0 and theta >= 0")
    return FirstOrderModel(k, tau, theta)


def _design(path, name: str, entry: dict):
    quality = entry.get("quality") if isinstance(entry.get("quality"), dict) else {}
    chosen = YAML_KEY.get(str(quality.get("structure", "fopdt")), "fopdt")
    params = entry.get(chosen)
    if chosen == "fopdt" or not isinstance(params, dict):
        return None, quality.get("fit_percent")
    try:
        return BUILDERS[chosen](params), quality.get("fit_percent")
    except (KeyError, TypeError, ValueError) as exc:
        raise TuningError(f"{path}: region {name}: its {chosen} model is incomplete "
                          f"({exc})") from None


def _steady_points(entry: dict, k: float) -> tuple:
    points = []
    for step in entry.get("steps") or []:
        try:
            u0, u1, y0 = float(step["from"]), float(step["to"]), float(step["initial_output"])
        except (KeyError, TypeError, ValueError):
            continue
        points += [(u0, y0), (u1, y0 + k * (u1 - u0))]
    return tuple(points)


def _region(path, i: int, entry) -> RegionModel:
    if not isinstance(entry, dict):
        raise TuningError(f"{path}: region {i + 1} is not a mapping")
    name = str(entry.get("region", i + 1))
    model = _fopdt(path, name, entry)
    rng = entry.get("output_range")
    output_range = None
    if isinstance(rng, list) and len(rng) == 2 and all(
            isinstance(v, (int, float)) and math.isfinite(v) for v in rng) and rng[1] > rng[0]:
        output_range = (float(rng[0]), float(rng[1]))
    design, fit = _design(path, name, entry)
    if fit is None:
        fit = entry.get("fit_percent")
    return RegionModel(name, model, output_range, _steady_points(entry, model.K), design,
                       float(fit) if isinstance(fit, (int, float)) else None,
                       tuple(str(w) for w in entry.get("warnings") or []),
                       _operating_point(entry))


def _operating_point(entry: dict) -> tuple[float, float] | None:
    point = entry.get("operating_point")
    try:
        return float(point["input"]), float(point["output"])
    except (KeyError, TypeError, ValueError):
        return None


def load_models(path: str | Path) -> ModelsFile:
    """The regions and region bounds of an `identify` YAML (see the module)."""
    data = read_yaml(path)
    entries = data.get("regions")
    if not isinstance(entries, list) or not entries:
        raise TuningError(f"{path}: no 'regions' list (write it with identify -o)")
    regions = [_region(path, i, e) for i, e in enumerate(entries)]
    try:
        bounds = tuple(float(b) for b in (data.get("region_bounds") or []))
    except (TypeError, ValueError):
        raise TuningError(f"{path}: region_bounds must be numbers") from None
    if len(bounds) != len(regions) - 1:
        raise TuningError(
            f"{path}: {len(regions)} region model(s) need {len(regions) - 1} region bounds, "
            f"got {list(bounds)}: run identify again with --bounds that give every region a "
            "step (no --bounds for one region), or make region_bounds one shorter than regions")
    plant = str(data.get("plant", "pt326"))  # files written before `plant` were the PT326's
    return ModelsFile(str(path), regions, bounds, plant,
                      tuple(str(w) for w in data.get("warnings") or []),
                      str(data.get("input_unit", "V") or ""),
                      str(data.get("output_unit", "degC") or ""))


def quality_problems(models: ModelsFile, min_fit: float) -> list[str]:
    """Why the models are not fit to tune (empty: they are)."""
    out = []
    for r in models.regions:
        if r.fit_percent is not None and not r.fit_percent >= min_fit:
            out.append(f"region {r.name}: the model fits {r.fit_percent:.1f} % (< {min_fit:g} "
                       "%, --min-fit)")
        out += [f"region {r.name}: identify warned: {w}" for w in r.warnings]
    out += [f"identify warned: {w}" for w in models.warnings]
    return out
