"""What the switching design hands the switching PI laws: their configuration from the tuned
gains, and the steady-state feedforward map from the identified steps. No ROS.

The only module of pt326_identification that builds the switching PI's configuration
(``pt326_control.controllers.switching_pi``); the params file is written by
:func:`.tuner.law_parameters`, through the controller node's own parameter schema.
"""

from __future__ import annotations

import numpy as np

from pt326_control.controllers import ConfigError
from pt326_control.controllers.switching_pi import SwitchingPIConfig
from pt326_identification.cli_support import InputError, rounded

#: The controller's defaults, for tune's options (--output-limits, --hysteresis).
DEFAULT_CONFIG = SwitchingPIConfig()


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
