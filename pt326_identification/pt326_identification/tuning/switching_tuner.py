"""The tuner of the switching PI laws (forms ``positional`` and ``velocity``): PI gains per
region to the specification (:mod:`.pi_design`), checked in closed loop with the law itself.
The :mod:`.tuner` interface; no ROS."""

from __future__ import annotations

from pt326_identification.tuning.models_check import TuningError
from pt326_identification.tuning.pi_design import TuningResult, tune
from pt326_identification.tuning.tuner import TuneRequest


def tune_switching(request: TuneRequest) -> TuningResult:
    models = request.models
    if models is None:
        raise TuningError(f"form {request.form} is tuned from region models (tune MODELS "
                          f"--form {request.form}, MODELS written by identify), not on a "
                          "twin")
    return tune(models.regions, models.bounds, request.spec, request.check,
                request.controller())
