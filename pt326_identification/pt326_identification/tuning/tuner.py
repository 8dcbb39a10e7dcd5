"""What a law's tuner is: the interface ``tune --form`` (and commissioning) call. No ROS.

A law that is tunable names its tuner in its class (``Controller.tuner = "module:function"``,
``pt326_control.controllers``); the registry finds it (``tuner_of(form)``). A tuner is a
function ``(TuneRequest) -> TuningResult``:

* :class:`TuneRequest`: the models ``identify`` wrote (:class:`~.models_check.ModelsFile`; or
  a digital twin, ``twin``),
  the specification, where the closed-loop check runs (:class:`~.pi_design.PlantCheck`, None:
  linear only), the law's name and the loop's settings (actuator limits, hysteresis, whether
  to use the steady-state map);
* :class:`~.pi_design.TuningResult`: per region what the gains achieve, the problems (empty:
  the specification is met), and ``config``: the law's complete config (a
  ``LawConfig``), which :func:`law_parameters` writes as the controller node's
  ``--params-file`` section through the node's own schema.

A tuner refuses what it cannot tune (a models file without what the law needs) with a
:class:`~.models_check.TuningError` whose message says why; ``tune`` prints it as one
``error:`` line (exit 2).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from pt326_control.control_loop import node_parameters
from pt326_control.controllers import ConfigError, tuner_of
from pt326_identification.cli_support import InputError
from pt326_identification.tuning.models_check import ModelsFile, TuningError
from pt326_identification.tuning.pi_design import PlantCheck, Specification, TuningResult

#: the controller node's name in the params file a tuner's result is written to
NODE = "switching_pi"


@dataclass(frozen=True)
class TuneRequest:
    """Everything a tuner is given (see the module)."""

    models: ModelsFile | None
    spec: Specification
    check: PlantCheck | None
    form: str
    output_limits: tuple[float, float]
    hysteresis: float
    feedforward: bool = True
    #: tuning on a digital twin (commissioning, ``tune --twin``): the twin (a PlantParams),
    #: the complete controller values to start from (the identified model in them), the
    #: twin's uncertainty (``twin_tuner.Uncertainty``) and the profile's setpoints; a tuner
    #: that cannot tune on a twin refuses such a request
    twin: object | None = None
    base_values: dict | None = None
    uncertainty: object | None = None
    setpoints: tuple[float, ...] = ()

    def controller(self) -> dict:
        """The loop's settings as the switching design takes them."""
        return {"output_min": self.output_limits[0], "output_max": self.output_limits[1],
                "hysteresis": self.hysteresis, "form": self.form,
                "feedforward": self.feedforward}

    def for_form(self, form: str) -> TuneRequest:
        return replace(self, form=form)


def run_tuner(request: TuneRequest) -> TuningResult:
    """The tuner of ``request.form``, run; an untunable or unknown form is refused with the
    reason (:class:`TuningError`)."""
    try:
        tuner = tuner_of(request.form)
    except ConfigError as exc:
        raise TuningError(str(exc)) from None
    return tuner(request)


def law_parameters(config, form: str) -> dict:
    """The controller node's section of a params file (``/**/switching_pi``: any namespace)
    for a tuned config, checked against the node's own parameter schema."""
    try:
        return node_parameters().section(NODE, {"form": form, **config.to_parameters()})
    except ValueError as exc:
        raise InputError(f"the tuned parameters cannot be written for the {NODE} node: "
                         f"{exc}") from None
