"""What the laws and the twin need, derived from a fitted heater model (:mod:`heater_fit`).
Plain Python; no ROS.

* :func:`region_models`: eq. (2)'s regional models K/(tau s + 1) for the paper's laws, each
  region's step as the paper made it (0 -> 1, 1 -> 2, 2 -> 3 V): K = (D(b) - D(a)) / (b - a),
  tau = tau(b) (the rising step's; the falling step's tau(a) beside it), with standard errors
  by the delta method from the fit's covariance.
* :func:`predictive_parameters`: form ``predictive``'s model (``predictive_config.py``): the
  feedforward map T_ss(u) and ``model_time_constants`` at inputs every
  :data:`MAP_STEP` V (the law interpolates them linearly; the fit's curves are cubic), the
  ``sensor_lag``, the ``transport_delay`` and ``heater_input_max``.
* :func:`twin_params`: the digital twin, a :class:`pt326_sim.plant.PlantParams` (write it
  with ``pt326_sim.plant_file.write_plant_file``): the fitted curves at the model's knots,
  un-scaled by the hole and throttle the bench was measured at (so the twin's own
  ``sensor_position`` and ``throttle_deg`` mean what they mean on the simulated bench), its
  lags, and its noise estimated from the residual.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from pt326_identification.identification.heater_fit import HeaterFit
from pt326_identification.identification.heater_model import HeaterModel
from pt326_sim.facts import REGION_BOUNDS, STAIRCASE_INPUTS
from pt326_sim.plant import PlantParams, PT326Plant

MAP_STEP = 0.25  # V between the predictive law's map points


def delta_std_error(fit: HeaterFit, quantity) -> float:
    """Standard error of ``quantity(model)`` by the delta method (numerical gradient)."""
    if fit.covariance is None:
        return math.inf
    p = fit.model.vector()
    grad = np.zeros(len(p))
    for i, v in enumerate(p):
        h = 1e-6 * max(abs(v), 1e-3)
        up, down = p.copy(), p.copy()
        up[i], down[i] = v + h, v - h
        try:
            grad[i] = (quantity(fit.model.with_vector(up))
                       - quantity(fit.model.with_vector(down))) / (2 * h)
        except ValueError:  # a parameter at its bound (e.g. a zero delay)
            grad[i] = (quantity(fit.model.with_vector(up)) - quantity(fit.model)) / h
    return float(math.sqrt(max(0.0, grad @ fit.covariance @ grad)))


def region_models(fit: HeaterFit) -> list[dict]:
    """Eq. (2)'s three regional models (see the module)."""
    edges = (STAIRCASE_INPUTS[0], *REGION_BOUNDS, STAIRCASE_INPUTS[-1])
    names = ("I", "II", "III")
    out = []
    for i, (a, b) in enumerate(zip(edges, edges[1:])):
        def gain(m, a=a, b=b):
            return float((m.steady_rise(b) - m.steady_rise(a)) / (b - a))

        def tau(m, b=b):
            return float(m.time_constant(b))

        def tau_fall(m, a=a):
            return float(m.time_constant(a))

        m = fit.model
        out.append({"region": names[i], "step_V": [a, b], "K": gain(m),
                    "K_std_error": delta_std_error(fit, gain), "tau": tau(m),
                    "tau_std_error": delta_std_error(fit, tau), "tau_falling": tau_fall(m),
                    "tau_falling_std_error": delta_std_error(fit, tau_fall),
                    "theta": m.transport_delay + m.sensor_lag})
    return out


def map_inputs(model: HeaterModel, step: float = MAP_STEP) -> list[float]:
    top = model.knots[-1]
    grid = set(np.round(np.arange(0.0, top + 1e-9, step), 6)) | set(model.knots)
    return sorted(float(v) for v in grid)


def predictive_parameters(model: HeaterModel) -> dict:
    """Form ``predictive``'s plant model (``switching_pi`` parameters)."""
    inputs = map_inputs(model)
    return {"use_feedforward": True,
            "feedforward_inputs": inputs,
            "feedforward_temperatures": [float(model.steady_state(u)) for u in inputs],
            "model_time_constants": [float(model.time_constant(u)) for u in inputs],
            "sensor_lag": float(model.sensor_lag),
            "transport_delay": float(model.transport_delay),
            "heater_input_max": float(model.input_max)}


def noise_levels(fit: HeaterFit, u, y, calibration=None) -> tuple[float, float]:
    """(noise_base V, noise_per_degree V/degC) of the measured signal, from the residual's
    sample-to-sample differences converted to volts by the calibration's slope."""
    cal = np.poly1d(calibration if calibration is not None else PlantParams().calibration)
    plant = PT326Plant(replace(PlantParams(), calibration=tuple(cal.coeffs)), seed=None)
    e = np.asarray(y) - fit.y_hat
    volts = np.array([plant.signal_for_temperature(t) for t in fit.y_hat])
    slope = np.polyder(cal)(volts)
    ev = e / slope
    d = np.abs(np.diff(ev)) * math.sqrt(math.pi) / 2  # E|diff| = 2 sigma / sqrt(pi)
    above = np.maximum(fit.y_hat[1:] - fit.model.ambient, 0.0)
    a = np.column_stack([np.ones(len(d)), above])
    (base, per), *_ = np.linalg.lstsq(a, d, rcond=None)
    return max(float(base), 0.0), max(float(per), 0.0)


def twin_params(fit: HeaterFit, u, y, sensor_position: int = 1, throttle_deg: float = 40.0,
                calibration=None, base: PlantParams | None = None) -> PlantParams:
    """The digital twin of the bench the record came from (see the module)."""
    base = base or PlantParams()
    m = fit.model
    flow = (throttle_deg / base.nominal_throttle_deg) ** -base.flow_exponent
    gain = base.position_gain[sensor_position - 1] * flow
    delays = list(base.position_delay)
    delays[sensor_position - 1] = m.transport_delay * throttle_deg / base.nominal_throttle_deg
    rise = np.maximum.accumulate([max(0.0, r / gain) for r in m.rise])
    noise_base, noise_per_degree = noise_levels(fit, u, y, calibration)
    return replace(base, ambient_temperature=float(m.ambient),
                   rise_points=tuple((float(k), float(r)) for k, r in zip(m.knots, rise)),
                   time_constant_points=tuple((float(k), float(t / flow))
                                              for k, t in zip(m.knots, m.time_constants)),
                   sensor_lag=float(m.sensor_lag), sensor_position=int(sensor_position),
                   position_delay=tuple(float(v) for v in delays),
                   throttle_deg=float(throttle_deg),
                   calibration=tuple(float(c) for c in (calibration if calibration is not None
                                                        else base.calibration)),
                   noise_base=noise_base, noise_per_degree=noise_per_degree)
