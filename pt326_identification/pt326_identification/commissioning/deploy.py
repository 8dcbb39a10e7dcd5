"""The identified plant model in a params file, for the main job's law. Plain Python; no ROS.

:func:`with_identified_model` copies a params file's data (the user's, or none) and sets,
in its ``switching_pi`` section, form ``predictive``'s plant model identified by
commissioning (``heater_derived.predictive_parameters``: the feedforward map,
``model_time_constants``, ``sensor_lag``, ``transport_delay``, ``heater_input_max``); every
other parameter (the gains, the driver's, the calibration's) stays as the user had it.
That file is the model alone (``params_model.yaml``); :func:`complete_params` is phase 7's
deployed file, with the tuned (or the kept) controller values.
"""

from __future__ import annotations

import copy

from pt326_driver.ros.params_files import node_values

SECTION = "/**/switching_pi"


def with_identified_model(data: dict | None, model_values: dict) -> dict:
    """A new params mapping: ``data`` with ``model_values`` in the controller's section
    (the ``/**/switching_pi`` section, made if missing, with ``form: predictive`` unless the
    file chose a form)."""
    out = copy.deepcopy(data or {})
    for key in [k for k in out if str(k) in ("switching_pi", "/switching_pi", SECTION)]:
        section = out[key].setdefault("ros__parameters", {}) if isinstance(out[key], dict) \
            else None
        if isinstance(section, dict):
            section.update(copy.deepcopy(model_values))
            break
    else:
        params = dict(copy.deepcopy(model_values))
        if "form" not in node_values(out, "switching_pi"):
            params = {"form": "predictive", **params}
        out = {SECTION: {"ros__parameters": params}, **out}
    return out


def complete_params(data: dict | None, controller: dict, sim: dict, interlock,
                    calibration, backend: str = "simulated") -> dict:
    """Phase 7: a complete params file (``/**/node:`` keys): the user's file (or none) with
    the driver's bench (``backend``: the one commissioned) and limits, the calibration
    (driver and calibration node equal), the controller's complete section (``controller``:
    the ``/**/switching_pi`` section ``tuner.law_parameters`` wrote) without the values the
    ``/**`` section sets once (``sample_time``, ``output_limits``), and that section.
    Everything else as it was."""
    out = copy.deepcopy(data or {})
    coefficients = [float(c) for c in calibration.coefficients]

    def section(name: str) -> dict:
        for key in out:
            if str(key) in (name, f"/{name}", f"/**/{name}"):
                return out[key].setdefault("ros__parameters", {})
        out[f"/**/{name}"] = {"ros__parameters": {}}
        return out[f"/**/{name}"]["ros__parameters"]

    driver = section("driver")
    driver["backend"] = backend  # the bench commissioned (its usb1208fs.* as the user had)
    driver["trip_temperature"] = float(interlock.trip_temperature)
    driver["trip_reset_margin"] = float(interlock.reset_margin)
    driver["calibration_coefficients"] = coefficients
    if driver["backend"] == "simulated":
        given = driver.get("sim") if isinstance(driver.get("sim"), dict) else {}
        driver["sim"] = {**given, **{k: v for k, v in sim.items() if v not in (None, "")}}
    section("calibration")["coefficients"] = coefficients
    values = dict(next(iter(controller.values()))["ros__parameters"])
    shared = {k: values.pop(k) for k in ("sample_time", "output_limits") if k in values}
    control = section("switching_pi")
    control.clear()
    control.update(values)
    root = out.pop("/**", None) or {"ros__parameters": {}}
    root.setdefault("ros__parameters", {}).update(shared)
    out["/**"] = root  # last: rcl applies sections in the order their keys first appear
    return out
