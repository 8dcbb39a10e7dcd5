"""What `tune` hands the switching PI controller: its configuration from the tuned gains, the
steady-state feedforward map, and the node's --params-file. No ROS.

The only module of pt326_identification that knows ``pt326_control.switching_pi``'s
configuration (moved here verbatim from ``tune.py``): when the controllers move to a registry
with parameter schemas, this is the file to change.
"""

from __future__ import annotations

import numpy as np

from pt326_control.switching_pi import ConfigError, SwitchingPIConfig

from .cli_support import InputError, params_file, rounded

#: The controller's defaults, for tune's options (--output-limits, --hysteresis, --form).
DEFAULT_CONFIG = SwitchingPIConfig()
FORMS = ("anti_windup", "paper")


def controller_config(gains, bounds, sample_time: float, base: dict) -> SwitchingPIConfig:
    """The switching PI configuration for per-region ``gains`` ((Kp, Ki) per region);
    ``base``: the other SwitchingPIConfig fields (output limits, hysteresis, form, the
    feedforward map)."""
    try:
        return SwitchingPIConfig(kp=tuple(g[0] for g in gains), ki=tuple(g[1] for g in gains),
                                 region_bounds=tuple(bounds),
                                 sample_time=sample_time, **base)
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


def switching_pi_parameters(config: SwitchingPIConfig) -> dict:
    parameters = {
        "kp": [float(v) for v in config.kp], "ki": [float(v) for v in config.ki],
        "region_bounds": [float(b) for b in config.region_bounds],
        "output_limits": [float(config.output_min), float(config.output_max)],
        "sample_time": float(config.sample_time), "hysteresis": float(config.hysteresis),
        "form": config.form,
        # the loop deployed is the loop checked: the derivative too (the node's default is
        # the recommended 0.2 s; tune's gains were checked with this value)
        "derivative_time": float(config.derivative_time),
        "derivative_filter": float(config.derivative_filter)}
    temps = [float(t) for t in config.feedforward_temperatures]
    parameters["use_feedforward"] = bool(temps)
    if temps:  # (an empty list has no type for ROS; without a map the node's stays unused)
        parameters["feedforward_temperatures"] = temps
        parameters["feedforward_inputs"] = [float(u) for u in config.feedforward_inputs]
    return params_file("switching_pi", parameters)
