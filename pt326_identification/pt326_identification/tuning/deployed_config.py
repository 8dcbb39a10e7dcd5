"""What `tune` hands the switching PI controller: its configuration from the tuned gains, the
steady-state feedforward map, and the node's --params-file. No ROS.

The only module of pt326_identification that builds the switching PI's configuration
(``pt326_control.controllers.switching_pi``); the params file is checked against the
controller node's own parameter schema.
"""

from __future__ import annotations

import numpy as np

from pt326_control.control_loop import node_parameters
from pt326_control.controllers import DEFAULT_FORM, ConfigError, forms
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_identification.cli_support import InputError, rounded

#: The controller's defaults, for tune's options (--output-limits, --hysteresis, --form).
DEFAULT_CONFIG = SwitchingPIConfig()
FORMS = forms()


def controller_config(gains, bounds, sample_time: float, base: dict) -> SwitchingPIConfig:
    """The switching PI configuration for per-region ``gains`` ((Kp, Ki) per region);
    ``base``: the other SwitchingPIConfig fields (output limits, hysteresis, the feedforward
    map; a ``form`` key is the law's, not the config's, and is left out)."""
    fields = {k: v for k, v in base.items() if k != "form"}
    try:
        return SwitchingPIConfig(kp=tuple(g[0] for g in gains), ki=tuple(g[1] for g in gains),
                                 region_bounds=tuple(bounds),
                                 sample_time=sample_time, **fields)
    except ConfigError as exc:
        raise InputError(f"controller configuration: {exc}") from None


def feedforward_map(models) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The steady-state map temperature -> input that holds it, from the identified steps
    (each input level once: the mean of the temperatures found for it), for the controller's
    setpoint feedforward. Empty if the steps do not give a map rising with the input."""
    levels: dict[float, list[float]] = {}
    for r in models:
        for u, y in r.steady_points:
            levels.setdefault(round(u, 6), []).append(y)
    if len(levels) < 2:
        return (), ()
    inputs = sorted(levels)
    temps = [float(np.mean(levels[u])) for u in inputs]
    if any(b <= a for a, b in zip(temps, temps[1:])):
        return (), ()
    return tuple(rounded(t) for t in temps), tuple(float(u) for u in inputs)


def switching_pi_parameters(config: SwitchingPIConfig, form: str = DEFAULT_FORM) -> dict:
    """The ``switching_pi`` section of a params file (``/**/switching_pi``: any namespace)
    for these gains, checked against the node's own parameter schema. The loop deployed is
    the loop checked: the derivative too (tune's gains were checked with this value)."""
    try:
        return node_parameters().section(
            "switching_pi", {"form": form, **config.to_parameters()})
    except ValueError as exc:  # e.g. one region: no bounds, which ROS cannot hold empty
        raise InputError(f"the gains cannot be written for the switching_pi node: {exc}") \
            from None
