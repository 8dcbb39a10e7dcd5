"""Phase 5 of ``commission``: the main job's law tuned on the twin through the controller
registry's tuner interface, and the paper's form tuned for the report. Plain Python; no ROS.

* form ``predictive`` (the main job's): its tuner (``tuner_of``) given a request with the
  twin (:mod:`..tuning.twin_tuner`: the search, against the twin's minimum-time bound, on
  perturbed twins and several noise seeds), from the user's controller values with the
  identified model in them;
* for the report: the old values (what the bench came with) and the new predicted on the twin
  over the main job's profile, and the paper's form (``positional``) tuned by the switching
  tuner on eq. (2)'s region models, checked on the twin.
"""

from __future__ import annotations

from pt326_control.controllers import DEFAULT_FORM
from pt326_control.setpoint_profile import SetpointProfile
from pt326_driver.ros.params_files import node_values
from pt326_identification.identification.process_models import FirstOrderModel
from pt326_identification.tuning import twin_tuner
from pt326_identification.tuning.models_check import ModelsFile, RegionModel, TuningError
from pt326_identification.tuning.pi_design import PlantCheck, Specification
from pt326_identification.tuning.tuner import TuneRequest, run_tuner
from pt326_sim.facts import REGION_BOUNDS

PAPER_FORM = "positional"


def _values(data: dict) -> dict:
    return {k: v for k, v in node_values(data, "switching_pi").items()}


def old_values(data: dict) -> dict:
    """The controller values the bench came with (the user's file; the law's defaults)."""
    return twin_tuner.controller_values(_values(data), {})


def region_models_file(models: dict) -> ModelsFile:
    """Eq. (2)'s region models as the switching tuner takes them."""
    regions = [RegionModel(r["region"], FirstOrderModel(r["K"], r["tau"], r["theta"]), None)
               for r in models["region_models"]]
    return ModelsFile("region models (commission)", regions, REGION_BOUNDS, "pt326", (), "V",
                      "degC")


def paper_form(models: dict, twin, values: dict) -> dict:
    """The paper's form tuned by the switching tuner, checked on the twin; what it gives."""
    request = TuneRequest(region_models_file(models), Specification(),
                          PlantCheck.bench(twin, 1), PAPER_FORM,
                          tuple(values["output_limits"]), float(values["hysteresis"]))
    try:
        result = run_tuner(request)
    except TuningError as exc:
        return {"form": PAPER_FORM, "met": False, "problems": [str(exc)]}
    return {"form": PAPER_FORM, "met": result.met, "problems": list(result.problems),
            "regions": [{"region": r.name, "kp": r.kp, "ki": r.ki,
                         "rise_s": r.bench.rise_time_s if r.bench else None,
                         "overshoot_pct": r.bench.overshoot_pct if r.bench else None}
                        for r in result.regions]}


def tune_on_twin(twin, models: dict, data: dict, setpoints, main_profile: SetpointProfile,
                 say=print) -> dict:
    """Phase 5 (see the module): {"values", "old_values", "search", "predicted", ...}."""
    model = {k: v for k, v in models["predictive"].items()}
    base = twin_tuner.controller_values(_values(data), model)
    request = TuneRequest(None, Specification(), None, DEFAULT_FORM,
                          tuple(base["output_limits"]), float(base["hysteresis"]),
                          twin=twin, base_values=base,
                          uncertainty=twin_tuner.Uncertainty.from_heater_model(
                              models["heater_model"]),
                          setpoints=tuple(setpoints))
    result = run_tuner(request)
    found = result.details
    old = old_values(data)
    predicted = {name: twin_tuner.predict(twin, v, main_profile, found.bound, 1)
                 for name, v in (("new", found.values), ("old", old))}
    for name, p in predicted.items():
        say(f"on the twin, {name} parameters: worst step at {p.score:.2f} of the goals, IAE "
            f"{p.iae:.1f} degC s")
    paper = paper_form(models, twin, found.values)
    say(f"the paper's form ({PAPER_FORM}) on the region models: "
        + ("meets the specification" if paper["met"] else "; ".join(paper["problems"])[:200]))
    return {"run": True, "form": DEFAULT_FORM, "values": found.values, "old_values": old,
            "changes": found.changes, "met_on_twin": found.met, "score": found.score,
            "problems": list(result.problems), "uncertainty": vars(found.uncertainty),
            "candidates": [{k: v for k, v in c.items() if k != "changes"}
                           for c in found.candidates],
            "bound": [b.as_dict() for b in found.bound],
            "predicted": {n: {"steps": p.steps, "score": p.score, "iae_degC_s": p.iae}
                          for n, p in predicted.items()},
            "paper_form": paper}
