"""What a control request from the page may say. Plain Python; no ROS.

The page can do only what ``ros2 topic pub setpoint`` and ``ros2 param set switching_pi ...``
could: publish a finite setpoint, set the controller's ``form``, ``kp`` or ``ki`` (through
its own parameter services, so its validation decides), call the driver's ``reset_trip``,
and start or stop a recording in the console's process. Nothing here writes
``actuator_command``. A request that is not well formed is refused with a :class:`ControlError`
that says why; the values themselves (a negative gain, a setpoint out of range) are judged
by the nodes, which give their reason.
"""

from __future__ import annotations

import math
import re

#: The controller parameters the page may set, and their kind.
SETTABLE = {"form": "string", "kp": "double_array", "ki": "double_array"}
MAX_GAINS = 16
_FORM_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,39}$")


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


def _gains(name: str, value) -> list[float]:
    if isinstance(value, str):  # "1.3, 1.5, 1.8" as typed
        parts = [p for p in re.split(r"[,\s]+", value.strip().strip("[]")) if p]
        try:
            value = [float(p) for p in parts]
        except ValueError:
            raise ControlError(f"{name} must be numbers separated by commas, got {value!r}") \
                from None
    if not isinstance(value, list) or not value:
        raise ControlError(f"{name} must be a non-empty list of numbers, got {value!r}")
    if len(value) > MAX_GAINS:
        raise ControlError(f"{name} holds at most {MAX_GAINS} gains")
    return [_number(v, f"each gain of {name}") for v in value]


def parse_parameters(body) -> dict[str, object]:
    """{'parameters': {'kp': [...], 'ki': [...], 'form': '...'}} -> {name: value}."""
    params = _mapping(body).get("parameters")
    if not isinstance(params, dict) or not params:
        raise ControlError("give 'parameters': an object with form, kp and/or ki")
    unknown = sorted(set(params) - set(SETTABLE))
    if unknown:
        raise ControlError(f"the console sets only {', '.join(SETTABLE)}; not {unknown}")
    out: dict[str, object] = {}
    for name, value in params.items():
        if SETTABLE[name] == "string":
            if not isinstance(value, str) or not _FORM_NAME.match(value):
                raise ControlError(f"{name} must be a name such as the controller lists, "
                                   f"got {value!r}")
            out[name] = value
        else:
            out[name] = _gains(name, value)
    return out


def parse_record(body) -> bool:
    on = _mapping(body).get("on")
    if not isinstance(on, bool):
        raise ControlError("give 'on': true or false")
    return on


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
