"""What a control request from the page may say. Plain Python; no ROS.

The page can do only what ``ros2 topic pub setpoint`` and ``ros2 param set switching_pi ...``
could: publish a finite setpoint, set the controller's ``form`` or a parameter of a law (the
names and types from the laws' schemas, :func:`law_schema`; through the controller's own
parameter services, so its validation decides), call the driver's ``reset_trip``,
and start or stop a recording in the console's process. Nothing here writes
``actuator_command``. A request that is not well formed is refused with a :class:`ControlError`
that says why; the values themselves (a negative gain, a setpoint out of range) are judged
by the nodes, which give their reason.
"""

from __future__ import annotations

import math
import re

from pt326_control.control_loop import loop_parameters, node_parameters
from pt326_control.controllers import ConfigError, controller_class
from pt326_sim.parameter_schema import Param, Schema

#: an array the page sets holds at most this many values
MAX_VALUES = 16
_FORM_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


def settable() -> Schema:
    """What the page may set: ``form`` and every registered law's own parameters (not the
    loop's, not read-only ones), declared as the controller node declares them (from the
    registry as it is now: a law registered at run time is included)."""
    loop = set(loop_parameters().names)
    return Schema(tuple(p for p in node_parameters()
                        if (p.name == "form" or p.name not in loop) and not p.read_only),
                  "console")


def law_schema(form: str | None) -> list[dict]:
    """The parameters of law ``form`` the page shows and sets, from its schema (names, types,
    defaults, bounds, choices, descriptions), as the node declares them; [] for a law this
    process does not know."""
    try:
        names = controller_class(form).parameters.names if form else ()
    except ConfigError:
        return []
    schema = settable()
    return [_describe(schema[n]) for n in names if n in schema and n != "form"]


def _describe(p: Param) -> dict:
    return {"name": p.name, "type": p.type_name, "default": p.default,
            "description": p.description, "constraints": p.constraints(),
            "bounds": list(p.bounds) if p.bounds else None,
            "choices": list(p.choices) if p.choices else None, "size": p.size}


class ControlError(ValueError):
    """A control request that is not well formed; the message says why."""


def _mapping(body) -> dict:
    if not isinstance(body, dict):
        raise ControlError("the request body must be a JSON object")
    return body


def _number(v, what: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ControlError(f"{what} must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise ControlError(f"{what} must be finite, got {v!r}")
    return v


def parse_setpoint(body) -> float:
    return _number(_mapping(body).get("value"), "the setpoint (degC)")


def _value(p: Param, value):
    """A value typed as the page sends it (an array may be "1.3, 1.5 1.8" as typed) in the
    parameter's type; its bounds are the node's to judge, with its reason."""
    kind = p.type_name.removesuffix("_array")
    if p.is_array and isinstance(value, str):
        parts = [v for v in re.split(r"[,\s]+", value.strip().strip("[]")) if v]
        if kind in ("double", "integer"):
            try:
                value = [float(v) for v in parts]
            except ValueError:
                raise ControlError(f"{p.name} must be numbers separated by commas, got "
                                   f"{value!r}") from None
        else:
            value = parts
    if p.is_array:
        if not isinstance(value, list) or not value:
            raise ControlError(f"{p.name} must be a non-empty list, got {value!r}")
        if len(value) > MAX_VALUES:
            raise ControlError(f"{p.name} holds at most {MAX_VALUES} values")
        return [_one(p, kind, v, f"each value of {p.name}") for v in value]
    return _one(p, kind, value, p.name)


def _one(p: Param, kind: str, v, what: str):
    if kind == "double":
        return _number(v, what)
    if kind == "integer":
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v != int(v):
            raise ControlError(f"{what} must be an integer, got {v!r}")
        return int(v)
    if kind == "bool":
        if not isinstance(v, bool):
            raise ControlError(f"{what} must be true or false, got {v!r}")
        return v
    if not isinstance(v, str) or (p.name == "form" and not _FORM_NAME.match(v)):
        raise ControlError(f"{what} must be a name such as the controller lists, got {v!r}")
    return v


def parse_parameters(body) -> dict[str, object]:
    """{'parameters': {'kp': [...], 'form': '...', ...}} -> {name: value}: names the page may
    set (:func:`settable`), each value in its parameter's type."""
    params = _mapping(body).get("parameters")
    if not isinstance(params, dict) or not params:
        raise ControlError("give 'parameters': an object with form and/or a law's parameters")
    schema = settable()
    unknown = sorted(set(params) - set(schema.names))
    if unknown:
        raise ControlError(f"the console sets form and the laws' own parameters; not "
                           f"{unknown}")
    return {name: _value(schema[name], value) for name, value in params.items()}


def parse_record(body) -> bool:
    on = _mapping(body).get("on")
    if not isinstance(on, bool):
        raise ControlError("give 'on': true or false")
    return on


def parse_hold(body) -> bool:
    hold = _mapping(body).get("hold")
    if not isinstance(hold, bool):
        raise ControlError("give 'hold': true (heater off, held) or false (release)")
    return hold


def parse_bench(body, benches) -> str:
    name = _mapping(body).get("bench")
    if not isinstance(name, str) or name not in benches:
        raise ControlError(f"unknown bench {name!r}; benches: {sorted(benches) or 'none yet'}")
    return name


def form_choices(description: str, constraints: str, current: str | None) -> list[str]:
    """The values the controller's ``form`` takes, read from its parameter descriptor
    ("one of a, b" in additional_constraints, or "...: a or b (..." in the description)."""
    found: list[str] = []
    m = re.search(r"one of ([\w, ]+)", constraints or "")
    if m:
        found = [w for w in re.split(r"[,\s]+", m.group(1)) if w]
    else:
        m = re.search(r":\s*(\w+(?:\s*(?:,|or)\s*\w+)+)", description or "")
        if m:
            found = [w for w in re.split(r"\s*(?:,|\bor\b)\s*", m.group(1)) if w]
    if current and current not in found:
        found.append(current)
    return found
