"""The tuner of form ``predictive``: a complete predictive config from the models ``identify``
wrote, checked on the closed loop with the predictive law itself. The :mod:`.tuner`
interface; no ROS.

Kept simple and honest, for commissioning to improve on:

* gains: the positional tuner's (:mod:`.switching_tuner`; the predictive law runs the same
  three PI laws, on the predicted temperature);
* the feedforward map (the predictor's steady-state model): from the identified steps, as
  the positional tuner writes it (:func:`.deployed_config.feedforward_map`); a models file
  without steps has none, and the law cannot run without it: refused;
* ``model_time_constants``: at each input of the map, the identified tau of the region whose
  step ends there (the region of the input just below it: the step 0 -> 1 V is region I's);
  at the map's lowest input, the lowest region's;
* the dead time: an FOPDT model lumps the sensor's lag into its dead time theta, so the
  predictor is given the regions' mean theta as ``transport_delay`` and no separate
  ``sensor_lag`` (0);
* everything else (learning, brake, filter): the law's defaults.

A request with a digital twin (commissioning, ``tune --twin``) is tuned on the twin instead:
:mod:`.twin_tuner` (the gains and the brake searched in closed loop against the twin's
minimum-time bound, with margin for its uncertainty and for noise).
"""

from __future__ import annotations

import bisect
from dataclasses import fields

import numpy as np

from pt326_control.controllers import ConfigError
from pt326_control.controllers.predictive_config import PredictiveConfig
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_identification.cli_support import rounded
from pt326_identification.tuning.deployed_config import feedforward_map
from pt326_identification.tuning.models_check import ModelsFile, TuningError
from pt326_identification.tuning.pi_design import (
    TuningResult,
    evaluate,
    neighbour_ratios,
    specification_problems,
)
from pt326_identification.tuning.switching_tuner import tune_switching
from pt326_identification.tuning.tuner import TuneRequest

FORM = "predictive"


def time_constants_at(models: ModelsFile, inputs) -> tuple[float, ...]:
    """The identified tau at each input of the map (see the module)."""
    taus = [r.model.tau for r in models.regions]
    return tuple(rounded(taus[min(bisect.bisect_left(models.bounds, u), len(taus) - 1)], 4)
                 for u in inputs)


def dead_time(models: ModelsFile) -> float:
    """The regions' mean identified dead time (s)."""
    return rounded(float(np.mean([r.model.theta for r in models.regions])), 4)


def predictive_config(models: ModelsFile, base: SwitchingPIConfig) -> PredictiveConfig:
    """The predictive config from the positional tuner's ``base`` and the models."""
    if not base.feedforward_inputs:
        raise TuningError(f"{models.path}: form predictive needs the steady-state map from the "
                          "identified steps (its predictor's model), and these models give "
                          "none (no steps rising with the input, or --no-feedforward); tune "
                          "--form positional needs no map")
    switching = {f.name: getattr(base, f.name) for f in fields(SwitchingPIConfig)}
    try:
        return PredictiveConfig(**switching,
                                model_time_constants=time_constants_at(
                                    models, base.feedforward_inputs),
                                transport_delay=dead_time(models), sensor_lag=0.0)
    except ConfigError as exc:
        raise TuningError(f"{models.path}: the identified models give no usable predictive "
                          f"config: {exc}") from None


def tune_on_twin(request: TuneRequest) -> TuningResult:
    """Form predictive tuned on ``request.twin`` (:mod:`.twin_tuner`)."""
    from pt326_identification.tuning import twin_tuner

    found = twin_tuner.search(request.twin, request.base_values, request.setpoints,
                              request.uncertainty or twin_tuner.Uncertainty())
    problems = [] if found.met else [
        f"on the twin the best parameters reach {found.score:.2f} of the goals (1 = at them; "
        "worst step, worst of the perturbed twins and seeds)"]
    return TuningResult([], problems, None, twin_tuner.config_of(found.values), {}, "twin",
                        FORM, found)


def tune_predictive(request: TuneRequest) -> TuningResult:
    if request.twin is not None:
        return tune_on_twin(request)
    if not request.feedforward or not feedforward_map(request.models.regions)[0]:
        predictive_config(request.models, SwitchingPIConfig())  # refused: no map
    positional = tune_switching(request.for_form("positional"))
    if not positional.met:
        return TuningResult(positional.regions, [f"the positional tuner, whose gains form "
                                                 f"predictive takes: {p}"
                                                 for p in positional.problems],
                            None, None, positional.ratios, positional.where, FORM)
    models, spec = request.models, request.spec
    config = predictive_config(models, positional.config)
    gains = list(zip(config.kp, config.ki))
    results = evaluate(models.regions, gains, config, spec, request.check, FORM)
    ratios = neighbour_ratios(gains)
    where = request.check.where if request.check is not None else ""
    problems = specification_problems(models.regions, results, spec, ratios, where)
    return TuningResult(results, problems, None, None if problems else config, ratios, where,
                        FORM)
